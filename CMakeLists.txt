cmake_minimum_required(VERSION 3.25)
project(teleopd VERSION 0.1.0 LANGUAGES C CXX)  # C: the DDS types idlc generates

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(TELEOP_BUILD_TESTS "Build the unit and integration tests" ON)
option(TELEOP_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(TELEOP_BUILD_FUZZERS "Build the libFuzzer targets (needs clang)" OFF)
option(TELEOP_WERROR "Treat compiler warnings as errors (CI turns this on)" OFF)
set(TELEOP_SANITIZE "" CACHE STRING "Comma-separated -fsanitize= list, e.g. address,undefined")

include(GNUInstallDirs)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(PkgConfig REQUIRED)

# Warnings and sanitizers apply to our own targets only.
add_library(teleop_build_flags INTERFACE)
target_compile_options(teleop_build_flags INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
  -Wno-sign-conversion $<$<BOOL:${TELEOP_WERROR}>:-Werror>)
if(TELEOP_SANITIZE)
  target_compile_options(teleop_build_flags INTERFACE -fsanitize=${TELEOP_SANITIZE} -fno-omit-frame-pointer
    -fno-sanitize-recover=all)
  target_link_options(teleop_build_flags INTERFACE -fsanitize=${TELEOP_SANITIZE})
endif()
install(TARGETS teleop_build_flags EXPORT teleopTargets)

add_subdirectory(control)
add_subdirectory(drivers)
add_subdirectory(vcan-sim)
add_subdirectory(config)
foreach(dir daemon systemd docs/man)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()

if(TELEOP_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(TELEOP_BUILD_FUZZERS)
  add_subdirectory(tests/fuzz)
endif()

include(CMakePackageConfigHelpers)
install(EXPORT teleopTargets NAMESPACE teleop:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/teleop)
# What the exported targets link: Eigen (control), libsocketcan (drivers), yaml-cpp (config),
# Cyclone DDS (dds_link).
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/teleopConfig.cmake
  "include(CMakeFindDependencyMacro)\n"
  "find_dependency(Eigen3 3.4 NO_MODULE)\n"
  "find_dependency(Threads)\n"
  "find_dependency(yaml-cpp)\n"
  "find_dependency(CycloneDDS 0.10)\n"
  "find_dependency(PkgConfig)\n"
  "pkg_check_modules(LIBSOCKETCAN REQUIRED IMPORTED_TARGET libsocketcan)\n"
  "include(\${CMAKE_CURRENT_LIST_DIR}/teleopTargets.cmake)\n")
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/teleopConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/teleopConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/teleopConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/teleop)

# The Debian package (CPack): cmake --build BUILD --target package.
include(systemd/packaging.cmake)
