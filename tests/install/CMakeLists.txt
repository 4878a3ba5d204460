# A lab's own project using teleopd's libraries after `cmake --install`: find_package(teleop)
# and link the exported targets. .ci/run builds and runs it against a fresh install.
cmake_minimum_required(VERSION 3.25)
project(teleop_install_check CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(teleop 0.1 REQUIRED)
add_executable(install_check main.cpp)
target_link_libraries(install_check PRIVATE teleop::control teleop::drivers teleop::config)
