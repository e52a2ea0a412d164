# A separate project that uses an installed OrganBEM exactly as an application would.
cmake_minimum_required(VERSION 3.25)
project(OrganBEMConsumer LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(OrganBEM CONFIG REQUIRED)
message(STATUS "OrganBEM ${OrganBEM_VERSION} from ${OrganBEM_DIR}")

add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE organbem::organbem)

# The Bullet embedding example, when the installed package has organbem::bullet.
if(TARGET organbem::bullet)
  add_executable(embed_bullet embed_bullet.cpp)
  target_link_libraries(embed_bullet PRIVATE organbem::bullet)
endif()
