add_executable(keysmith keysmith.cpp)
target_link_libraries(keysmith PRIVATE keysmith_core)
target_compile_options(keysmith PRIVATE ${KEYSMITH_WARNINGS})
