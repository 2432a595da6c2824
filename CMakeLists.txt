cmake_minimum_required(VERSION 3.22)
project(keysmith VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(TinyGLTF REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(Threads REQUIRED)
find_package(embree 3 REQUIRED)       # closest points (correspondence, mirror map), ray-traced renders

set(KEYSMITH_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion)

# KEYSMITH_SANITIZE: AddressSanitizer and UndefinedBehaviorSanitizer in every
# target (scripts/sanitize.sh builds the CLI and the unit tests so, runs the
# fast tier and the bad-input corpus, then the fuzzers). KEYSMITH_FUZZ
# (clang): the libFuzzer harnesses of the readers (tests/fuzz), the library
# instrumented for them.
option(KEYSMITH_SANITIZE "build everything with ASan + UBSan" OFF)
option(KEYSMITH_FUZZ "build the libFuzzer harnesses (clang)" OFF)
if(KEYSMITH_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
  # compute/vulkan/context.cpp keeps lavapipe loaded (tests/sanitizer_suppressions.txt says why)
  set_source_files_properties(compute/vulkan/context.cpp PROPERTIES COMPILE_DEFINITIONS KEYSMITH_SANITIZE_BUILD=1)
endif()
if(KEYSMITH_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "KEYSMITH_FUZZ needs clang (libFuzzer): configure with CXX=clang++")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

# The library: the per-triangle kernels (compute/) and the host model, I/O,
# method and analysis (host/). Each folder adds its own sources; the renderer
# is a library of its own (host/render).
add_library(keysmith_core STATIC)
target_include_directories(keysmith_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(keysmith_core PUBLIC Eigen3::Eigen TinyGLTF::TinyGLTF nlohmann_json::nlohmann_json Threads::Threads
                      embree)
target_compile_options(keysmith_core PRIVATE ${KEYSMITH_WARNINGS})
# The version `keysmith --version` prints and every output and report records.
target_compile_definitions(keysmith_core PUBLIC KEYSMITH_VERSION="${PROJECT_VERSION}")

add_subdirectory(shaders)
add_subdirectory(compute)
add_subdirectory(host)
add_subdirectory(tools)

include(CTest)
if(BUILD_TESTING)
  add_subdirectory(tests)
endif()
if(KEYSMITH_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
