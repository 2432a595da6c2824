# The host library, one folder per layer; includes only run downwards:
#   core/     mesh model, errors, mesh operations (mesh_ops), the Embree scene and closest
#             points, welding, text-line files, atomic files
#   io/       file formats: glTF, OBJ, pairs, markers, region labels      (core)
#   method/   the stages of docs/method.md and the batch loop that calls them;
#             correspondence/ for characters of different topology        (core, io, compute)
#   analysis/ evaluation, example suggestions, JSON reports               (core, io, method)
#   batch/    jobs as dependable batches: fingerprints, resumable state,
#             shards and their merge                 (core, io, method, analysis)
#   render/   Embree renders, images and diffs: its own library, the only
#             code that links OpenImageIO                                  (core, io)
#   api/      the public API (include/keysmith/) over all of them
# tests/layering_check.sh checks these rules; each folder is a library of its
# own (keysmith_layer, top-level CMakeLists.txt), linked only to the layers
# below it.
set(H ${CMAKE_CURRENT_SOURCE_DIR})
keysmith_layer(keysmith_host_core SOURCES ${H}/core/*.cpp LINKS keysmith_compute embree)
keysmith_layer(keysmith_io SOURCES ${H}/io/*.cpp LINKS keysmith_host_core TinyGLTF::TinyGLTF nlohmann_json::nlohmann_json)
keysmith_layer(keysmith_method SOURCES ${H}/method/*.cpp ${H}/method/correspondence/*.cpp LINKS keysmith_io)
keysmith_layer(keysmith_analysis SOURCES ${H}/analysis/*.cpp LINKS keysmith_method)
keysmith_layer(keysmith_batch SOURCES ${H}/batch/*.cpp LINKS keysmith_analysis)
keysmith_layer(keysmith_api SOURCES ${H}/api/*.cpp LINKS keysmith_batch)

# libkeysmith.so: the public API (include/keysmith/) with every layer inside
# it; it needs only Eigen of its users (installed as keysmith::keysmith,
# cmake/install.cmake).
# (The API's few sources are compiled again for it, as they export what
# keysmith_api's copies, linked into the executables, need not.)
file(GLOB KEYSMITH_API_SOURCES CONFIGURE_DEPENDS ${H}/api/*.cpp)
add_library(keysmith_shared SHARED ${KEYSMITH_API_SOURCES})
target_link_libraries(keysmith_shared PRIVATE keysmith_batch PUBLIC Eigen3::Eigen)
target_compile_options(keysmith_shared PRIVATE ${KEYSMITH_WARNINGS})
target_include_directories(keysmith_shared INTERFACE $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
                                                     $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
set_target_properties(keysmith_shared PROPERTIES OUTPUT_NAME keysmith EXPORT_NAME keysmith
                                                 VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})

add_subdirectory(render)
