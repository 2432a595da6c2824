# `cmake --install build --prefix P` and the Debian package (CPack):
#   P/bin/keysmith, keysmith-render          the command line (keysmith runs keysmith-render from its own folder)
#   P/lib/libkeysmith.so                     the public API (target keysmith::keysmith)
#   P/include/keysmith/*.h                   its headers (<keysmith/keysmith.h>)
#   P/lib/cmake/keysmith/                    keysmithConfig.cmake for find_package(keysmith CONFIG)
#   P/lib/python3/dist-packages/keysmith*.so the Python module (clients/python/CMakeLists.txt)
#   P/share/keysmith/keysmith_blender.zip    the Blender add-on
#   P/share/doc/keysmith/                    README, the reference documents and the report schemas
include(CMakePackageConfigHelpers)

install(TARGETS keysmith keysmith-render RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT cli)
install(TARGETS keysmith_shared EXPORT keysmithTargets
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT library NAMELINK_COMPONENT library)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/include/keysmith DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT library)
install(EXPORT keysmithTargets NAMESPACE keysmith:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/keysmith
        COMPONENT library)
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/keysmithConfig.cmake.in
                              ${PROJECT_BINARY_DIR}/keysmithConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/keysmith)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/keysmithConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/keysmithConfig.cmake ${PROJECT_BINARY_DIR}/keysmithConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/keysmith COMPONENT library)
install(FILES ${PROJECT_BINARY_DIR}/keysmith_blender.zip DESTINATION ${CMAKE_INSTALL_DATADIR}/keysmith COMPONENT blender)
install(FILES ${PROJECT_SOURCE_DIR}/README.md ${PROJECT_SOURCE_DIR}/BENCHMARKS.md ${PROJECT_SOURCE_DIR}/EVALUATION.md
        DESTINATION ${CMAKE_INSTALL_DOCDIR} COMPONENT docs)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR} COMPONENT docs)

# The Debian package: `cpack -G DEB` in the build folder (scripts/package.sh).
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME keysmith)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_CONTACT "keysmith maintainers <keysmith@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "facial blendshapes for a new character, in that character's style")
set(CPACK_DEBIAN_PACKAGE_SECTION graphics)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
# The shared libraries it links (Embree, TBB, the Vulkan loader, OpenImageIO,
# libstdc++, Python's none: the module needs only the interpreter), found by dpkg-shlibdeps.
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "python3 (>= 3.11), python3-numpy, libeigen3-dev")
set(CPACK_DEBIAN_PACKAGE_SUGGESTS "mesa-vulkan-drivers, blender")
include(CPack)
