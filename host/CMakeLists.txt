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
# tests/layering_check.sh checks these rules.
file(GLOB KEYSMITH_HOST_SOURCES CONFIGURE_DEPENDS
     ${CMAKE_CURRENT_SOURCE_DIR}/core/*.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/io/*.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/method/*.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/method/correspondence/*.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/analysis/*.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/batch/*.cpp)
target_sources(keysmith_core PRIVATE ${KEYSMITH_HOST_SOURCES})

add_subdirectory(render)
