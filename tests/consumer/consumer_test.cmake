# Included from tests/CMakeLists.txt: installs OrganBEM into the build tree, then configures, builds and
# runs tests/consumer against that install, as four ctest tests chained by fixtures.
set(_prefix ${PROJECT_BINARY_DIR}/consumer_prefix)
set(_build ${PROJECT_BINARY_DIR}/consumer_build)

add_test(NAME consumer.install
  COMMAND ${CMAKE_COMMAND} --install ${PROJECT_BINARY_DIR} --prefix ${_prefix} --config $<CONFIG>)
add_test(NAME consumer.configure
  COMMAND ${CMAKE_COMMAND} --fresh -S ${CMAKE_CURRENT_LIST_DIR} -B ${_build} -G ${CMAKE_GENERATOR}
          -DCMAKE_BUILD_TYPE=$<CONFIG> -DCMAKE_CXX_COMPILER=${CMAKE_CXX_COMPILER}
          -DCMAKE_PREFIX_PATH=${_prefix})
add_test(NAME consumer.build COMMAND ${CMAKE_COMMAND} --build ${_build} --config $<CONFIG>)
add_test(NAME consumer.run COMMAND ${_build}/consumer)

set_tests_properties(consumer.install PROPERTIES FIXTURES_SETUP organbem_installed)
set_tests_properties(consumer.configure PROPERTIES
  FIXTURES_REQUIRED organbem_installed FIXTURES_SETUP organbem_consumer_configured)
set_tests_properties(consumer.build PROPERTIES
  FIXTURES_REQUIRED "organbem_installed;organbem_consumer_configured" FIXTURES_SETUP organbem_consumer_built)
set_tests_properties(consumer.run PROPERTIES
  FIXTURES_REQUIRED "organbem_installed;organbem_consumer_configured;organbem_consumer_built"
  ENVIRONMENT "OMP_NUM_THREADS=2")
set_tests_properties(consumer.install consumer.configure consumer.build consumer.run PROPERTIES
  LABELS consumer TIMEOUT 300)

add_test(NAME consumer.embed_bullet COMMAND ${_build}/embed_bullet)
set_tests_properties(consumer.embed_bullet PROPERTIES
  FIXTURES_REQUIRED "organbem_installed;organbem_consumer_configured;organbem_consumer_built"
  ENVIRONMENT "OMP_NUM_THREADS=2" LABELS consumer TIMEOUT 300)
# The embedding links organbem::bullet only: it must not load the IO stack (issue 13 section 4).
add_test(NAME consumer.bullet_links_no_io
  COMMAND ${CMAKE_COMMAND} -DBINARY=${_build}/embed_bullet
          "-DFORBIDDEN=libyaml-cpp;libassimp;libOpenMesh;liborganbem_io;liborganbem_scene"
          -P ${CMAKE_CURRENT_LIST_DIR}/check_links.cmake)
set_tests_properties(consumer.bullet_links_no_io PROPERTIES
  FIXTURES_REQUIRED "organbem_installed;organbem_consumer_configured;organbem_consumer_built"
  LABELS consumer TIMEOUT 60)
