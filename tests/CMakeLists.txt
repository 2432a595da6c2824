find_package(GTest REQUIRED)
include(GoogleTest)
file(GLOB KEYSMITH_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(keysmith_tests ${KEYSMITH_TEST_SOURCES})
target_link_libraries(keysmith_tests PRIVATE keysmith_core GTest::gtest GTest::gtest_main)
target_compile_definitions(keysmith_tests PRIVATE
  KEYSMITH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  KEYSMITH_BINARY="$<TARGET_FILE:keysmith>")
add_dependencies(keysmith_tests keysmith)
gtest_discover_tests(keysmith_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
