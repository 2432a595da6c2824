# Clients of the library beside the command line: the Python module
# (clients/python) and the Blender add-on (clients/blender), which uses the
# module in-process when it imports, else the command line.
add_subdirectory(python)

# The add-on as Blender installs it (Edit > Preferences > Add-ons > Install).
set(KEYSMITH_ADDON_ZIP ${PROJECT_BINARY_DIR}/keysmith_blender.zip)
file(GLOB KEYSMITH_ADDON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/blender/keysmith_blender/*.py)
add_custom_command(OUTPUT ${KEYSMITH_ADDON_ZIP}
                   COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/blender/make_zip.sh ${KEYSMITH_ADDON_ZIP}
                   DEPENDS ${KEYSMITH_ADDON_SOURCES} ${CMAKE_CURRENT_SOURCE_DIR}/blender/make_zip.sh
                   COMMENT "Zipping the Blender add-on")
add_custom_target(keysmith_blender_zip ALL DEPENDS ${KEYSMITH_ADDON_ZIP})
