# Tier 2: the daemon's cycle and the emulated drives in one process over the MemoryBus.
add_executable(test_integration test_daemon_sim.cpp ${PROJECT_SOURCE_DIR}/daemon/src/allocation_counter.cpp)
target_include_directories(test_integration PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
target_compile_definitions(test_integration PRIVATE TELEOP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(test_integration PRIVATE teleop::daemon teleop::emulator_config GTest::gtest GTest::gtest_main
  teleop_build_flags)
gtest_discover_tests(test_integration DISCOVERY_TIMEOUT 60 PROPERTIES LABELS integration)

# The embedded default for 10 s in real time (wall clock): teleopd's own summary must show no
# allocation and no minor fault in the cycle. The README's 60 s run is the same with 60.
add_test(NAME teleopd_realtime_run
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/realtime_run.sh $<TARGET_FILE:teleopd>
          ${PROJECT_SOURCE_DIR}/config/examples/paper-sim.yaml 10)
set_tests_properties(teleopd_realtime_run PROPERTIES LABELS integration TIMEOUT 120 RUN_SERIAL TRUE)

add_test(NAME teleopd_check_config
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_config_cli.sh $<TARGET_FILE:teleopd> ${PROJECT_SOURCE_DIR})
set_tests_properties(teleopd_check_config PROPERTIES LABELS integration TIMEOUT 120)

# Outputs that cannot be written: refused at start, or a non-zero exit and no truncated file.
add_test(NAME teleopd_outputs
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/outputs_cli.sh $<TARGET_FILE:teleopd> ${PROJECT_SOURCE_DIR})
set_tests_properties(teleopd_outputs PROPERTIES LABELS integration TIMEOUT 60 SKIP_RETURN_CODE 77)
