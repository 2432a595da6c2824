# Ray-traced renders, contact sheets, heat maps and image diffs: linked only by
# keysmith-render and its tests, so the commands that compute blendshapes do
# not load OpenImageIO's ~265 shared libraries at start-up.
#
# PNG/EXR through OpenImageIO, found by pkg-config: Debian's OpenImageIO CMake
# package names OpenCV include paths and tool binaries that its -dev package
# does not pull in.
find_package(PkgConfig REQUIRED)
pkg_check_modules(OIIO REQUIRED IMPORTED_TARGET OpenImageIO)

keysmith_layer(keysmith_render SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp LINKS keysmith_io)
target_link_libraries(keysmith_render PRIVATE PkgConfig::OIIO)
