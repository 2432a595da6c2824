# The `keysmith` command: one file per subcommand (cmd_*.cpp) over shared
# option parsing (cli.cpp), dispatched from keysmith.cpp's command table.
file(GLOB KEYSMITH_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli.cpp ${CMAKE_CURRENT_SOURCE_DIR}/cmd_*.cpp)
add_executable(keysmith keysmith.cpp ${KEYSMITH_CLI_SOURCES})
target_link_libraries(keysmith PRIVATE keysmith_core)
target_compile_options(keysmith PRIVATE ${KEYSMITH_WARNINGS})

# Rebuilds examples/ict_face from ../shared/data (how the bundled files were made).
add_executable(make_example make_example.cpp)
target_link_libraries(make_example PRIVATE keysmith_core)
target_compile_options(make_example PRIVATE ${KEYSMITH_WARNINGS})

# Stage timings per backend on the full ICT head (BENCHMARKS.md).
add_executable(bench bench.cpp cli.cpp)
target_link_libraries(bench PRIVATE keysmith_core)
target_compile_options(bench PRIVATE ${KEYSMITH_WARNINGS})
