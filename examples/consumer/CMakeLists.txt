# A project outside cathflow that uses the installed package.
cmake_minimum_required(VERSION 3.25)
project(cathflow_consumer CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(cathflow REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE cathflow::core)
