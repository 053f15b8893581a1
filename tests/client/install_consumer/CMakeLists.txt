# A project outside the tree that uses an installed depth client.
cmake_minimum_required(VERSION 3.25)
project(depth_client_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(DepthClient 0.1 CONFIG REQUIRED)
add_executable(consumer main.cc)
target_link_libraries(consumer PRIVATE depth::client)
