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

# The real characters the tests, the bench and the fidelity scripts use
# (data/README.md: ICT-FaceKit, the MakeHuman head, Godette, with their
# markers and pairs), part of the repository.
set(KEYSMITH_DATA_DIR ${PROJECT_SOURCE_DIR}/data CACHE PATH "the test characters (data/ of the repository)")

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
  # compute/vulkan/context.cpp keeps lavapipe loaded (tests/sanitizer_suppressions.txt says why;
  # compute/CMakeLists.txt sets it)
endif()
if(KEYSMITH_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "KEYSMITH_FUZZ needs clang (libFuzzer): configure with CXX=clang++")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

# The library, one static library per layer, so that the link graph enforces
# the include rules of README's "Architecture" (tests/layering_check.sh
# checks the includes themselves):
#   keysmith_compute   compute/: the per-triangle kernels and their backends
#   keysmith_host_core host/core/: mesh model, errors, mesh operations, Embree
#   keysmith_io        host/io/: file formats
#   keysmith_method    host/method/: the stages of docs/method.md and the jobs
#   keysmith_analysis  host/analysis/: evaluation, suggestions, reports
#   keysmith_batch     host/batch/: fingerprints, resumable state, shards
#   keysmith_api       host/api/: the public API of include/keysmith/
#   keysmith_render    host/render/: renders and image diffs (OpenImageIO)
# keysmith_core is all of them but the renderer, for the tools and tests;
# libkeysmith.so (target keysmith::keysmith once installed) exports the public
# API alone. Position-independent code so that the same objects link into the
# executables, the shared library and the Python module; hidden visibility so
# that only the public API (KEYSMITH_API) is exported.
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_CXX_VISIBILITY_PRESET hidden)
set(CMAKE_VISIBILITY_INLINES_HIDDEN ON)
include(GNUInstallDirs)

# keysmith_layer(<name> <folder globs>... LINKS <targets>...): one layer's library.
function(keysmith_layer name)
  cmake_parse_arguments(PARSE_ARGV 1 L "" "" "SOURCES;LINKS")
  file(GLOB sources CONFIGURE_DEPENDS ${L_SOURCES})
  add_library(${name} STATIC ${sources})
  target_include_directories(${name} PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
                                            $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>)
  target_link_libraries(${name} PUBLIC ${L_LINKS})
  target_compile_options(${name} PRIVATE ${KEYSMITH_WARNINGS})
endfunction()

add_subdirectory(shaders)
add_subdirectory(compute)
add_subdirectory(host)
add_library(keysmith_core INTERFACE)
target_link_libraries(keysmith_core INTERFACE keysmith_api)
add_subdirectory(tools)
add_subdirectory(clients)
include(cmake/install.cmake)

include(CTest)
if(BUILD_TESTING)
  add_subdirectory(tests)
endif()
if(KEYSMITH_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
