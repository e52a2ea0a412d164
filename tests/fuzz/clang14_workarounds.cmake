# Included by tests/fuzz/CMakeLists.txt in a clang < 16 build (the fuzz build, the TSan preset): clang 14 rejects
# C++20 lambdas that capture a structured binding ("reference to local binding 'name' declared in enclosing
# function"), which plugin/core/mesh_generate.cpp does once (Params::Params). Until that line captures explicitly
# ([&name = name]), the library compiles a copy with that one capture rewritten; #line keeps file and line numbers
# of diagnostics and stack traces on the original. When the pattern is gone, nothing is patched.
set(_src ${PROJECT_SOURCE_DIR}/plugin/core/mesh_generate.cpp)
set(_pattern "[&](const char* p) { return name == p; }")
file(READ ${_src} _text)
string(FIND "${_text}" "${_pattern}" _at)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${_src})
if(NOT _at EQUAL -1)
  string(REPLACE "${_pattern}" "[&name = name](const char* p) { return name == p; }" _text "${_text}")
  set(_copy ${CMAKE_CURRENT_BINARY_DIR}/clang14/mesh_generate.cpp)
  file(CONFIGURE OUTPUT ${_copy} CONTENT "#line 1 \"${_src}\"\n${_text}" @ONLY)
  set_source_files_properties(${_src} TARGET_DIRECTORY organbem PROPERTIES HEADER_FILE_ONLY ON)
  target_sources(organbem PRIVATE ${_copy})
  set_source_files_properties(${_copy} PROPERTIES COMPILE_OPTIONS "-iquote;${PROJECT_SOURCE_DIR}/plugin/core")
  message(STATUS "clang ${CMAKE_CXX_COMPILER_VERSION}: compiling plugin/core/mesh_generate.cpp with an explicit "
                 "capture of the structured binding 'name' (tests/fuzz/clang14_workarounds.cmake)")
endif()
