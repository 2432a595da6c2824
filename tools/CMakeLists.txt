# The `keysmith` command: one file per subcommand (cmd_*.cpp) over shared
# option parsing on CLI11 (cli.cpp) and one table of every command's options
# (commands.cpp), dispatched from keysmith.cpp's command table. The
# render commands are a program of their own, keysmith-render, which keysmith
# runs for them: only it links the renderer and OpenImageIO.
set(KEYSMITH_RENDER_COMMANDS ${CMAKE_CURRENT_SOURCE_DIR}/cmd_render.cpp ${CMAKE_CURRENT_SOURCE_DIR}/cmd_diff.cpp
                             ${CMAKE_CURRENT_SOURCE_DIR}/cmd_sheet.cpp)
file(GLOB KEYSMITH_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cmd_*.cpp)
list(REMOVE_ITEM KEYSMITH_CLI_SOURCES ${KEYSMITH_RENDER_COMMANDS})
find_package(CLI11 2.1 REQUIRED CONFIG)
add_library(keysmith_cli STATIC cli.cpp commands.cpp)
target_link_libraries(keysmith_cli PUBLIC keysmith_core PRIVATE CLI11::CLI11)
target_compile_options(keysmith_cli PRIVATE ${KEYSMITH_WARNINGS})

add_executable(keysmith keysmith.cpp progress.cpp ${KEYSMITH_CLI_SOURCES})
target_link_libraries(keysmith PRIVATE keysmith_cli)
target_compile_options(keysmith PRIVATE ${KEYSMITH_WARNINGS})

add_executable(keysmith-render keysmith_render.cpp ${KEYSMITH_RENDER_COMMANDS})
target_link_libraries(keysmith-render PRIVATE keysmith_cli keysmith_render)
target_compile_options(keysmith-render PRIVATE ${KEYSMITH_WARNINGS})
# `keysmith render` runs it: building keysmith builds it too.
add_dependencies(keysmith keysmith-render)

# Rebuilds examples/ict_face from data/ict (how the bundled files were made).
add_executable(make_example make_example.cpp)
target_link_libraries(make_example PRIVATE keysmith_core)
target_compile_definitions(make_example PRIVATE KEYSMITH_DATA_DIR="${KEYSMITH_DATA_DIR}")
target_compile_options(make_example PRIVATE ${KEYSMITH_WARNINGS})

# Stage timings per backend on the full ICT head (BENCHMARKS.md).
add_executable(bench bench.cpp)
target_link_libraries(bench PRIVATE keysmith_cli)
target_compile_definitions(bench PRIVATE KEYSMITH_DATA_DIR="${KEYSMITH_DATA_DIR}")
target_compile_options(bench PRIVATE ${KEYSMITH_WARNINGS})
