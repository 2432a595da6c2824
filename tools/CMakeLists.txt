add_executable(keysmith keysmith.cpp)
target_link_libraries(keysmith PRIVATE keysmith_core)
target_compile_options(keysmith PRIVATE ${KEYSMITH_WARNINGS})

# Rebuilds examples/ict_face from ../shared/data (how the bundled files were made).
add_executable(make_example make_example.cpp)
target_link_libraries(make_example PRIVATE keysmith_core)
target_compile_options(make_example PRIVATE ${KEYSMITH_WARNINGS})
