# libFuzzer targets, built when TELEOP_BUILD_FUZZERS is ON (clang++ only):
#   CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DTELEOP_BUILD_FUZZERS=ON
#   cmake --build build-fuzz --target fuzz_canopen_decoders
#   build-fuzz/tests/fuzz/fuzz_canopen_decoders -max_total_time=30
# The sources under test are compiled into the fuzzer itself so that they carry the coverage
# instrumentation (the teleop::drivers library is built without it).
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "TELEOP_BUILD_FUZZERS=ON needs clang++ (configure with CXX=clang++)")
endif()

set(TELEOP_DRIVERS_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../../drivers)
set(TELEOP_FUZZ_FLAGS -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined
  -fno-omit-frame-pointer)

add_executable(fuzz_canopen_decoders
  fuzz_canopen_decoders.cpp
  ${TELEOP_DRIVERS_DIR}/src/canopen_codec.cpp
  ${TELEOP_DRIVERS_DIR}/src/canopen_sdo_client.cpp
  ${TELEOP_DRIVERS_DIR}/src/canopen_heartbeat.cpp
  ${TELEOP_DRIVERS_DIR}/src/canopen_emcy.cpp
  ${TELEOP_DRIVERS_DIR}/src/cia402_cyclic.cpp
  ${TELEOP_DRIVERS_DIR}/src/cia402_boot_plan.cpp
  ${TELEOP_DRIVERS_DIR}/src/cia402_drive.cpp
  ${TELEOP_DRIVERS_DIR}/src/cia402_failure_text.cpp
  ${TELEOP_DRIVERS_DIR}/src/force_sensor.cpp
)
target_include_directories(fuzz_canopen_decoders PRIVATE ${TELEOP_DRIVERS_DIR}/include)
target_compile_options(fuzz_canopen_decoders PRIVATE ${TELEOP_FUZZ_FLAGS})
target_link_options(fuzz_canopen_decoders PRIVATE ${TELEOP_FUZZ_FLAGS})
target_link_libraries(fuzz_canopen_decoders PRIVATE teleop::error teleop_build_flags)

# The CiA 306 EDS reader (text input) and its writer.
add_executable(fuzz_eds_parser
  fuzz_eds_parser.cpp
  ${TELEOP_DRIVERS_DIR}/src/canopen_eds.cpp
  ${TELEOP_DRIVERS_DIR}/src/canopen_eds_write.cpp
)
target_include_directories(fuzz_eds_parser PRIVATE ${TELEOP_DRIVERS_DIR}/include)
target_compile_options(fuzz_eds_parser PRIVATE ${TELEOP_FUZZ_FLAGS})
target_link_options(fuzz_eds_parser PRIVATE ${TELEOP_FUZZ_FLAGS})
target_link_libraries(fuzz_eds_parser PRIVATE teleop::error teleop_build_flags)
