# A program outside keysmith's build, as a pipeline would write one: it finds
# the installed package and links keysmith::keysmith. scripts/install_check.sh
# configures it against an installed prefix (-DCMAKE_PREFIX_PATH=P).
cmake_minimum_required(VERSION 3.22)
project(keysmith_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(keysmith 0.1 CONFIG REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE keysmith::keysmith)
