# A program outside the tree that uses the installed package (tests/install/run_consumer.cmake).
cmake_minimum_required(VERSION 3.20)
project(depaint_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(depaint REQUIRED)
add_executable(consumer consumer.cpp)
target_link_libraries(consumer PRIVATE depaint::depaint)
