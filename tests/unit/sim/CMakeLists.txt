teleop_add_test(test_sim test_plant.cpp test_experiments.cpp test_delay_experiment.cpp)
# Issue 11: the calibration controller and its analysis against the plant, in lockstep.
teleop_add_test(test_calibration_accuracy test_calibration_accuracy.cpp)
target_link_libraries(test_calibration_accuracy PRIVATE teleop::sim teleop::daemon teleop::config)
target_compile_definitions(test_calibration_accuracy PRIVATE TELEOP_CONFIG_EXAMPLES_DIR="${PROJECT_SOURCE_DIR}/config/examples")
target_link_libraries(test_sim PRIVATE teleop::sim)

# The CAN device emulator; allocation_counter.cpp replaces operator new for the zero-allocation tests.
teleop_add_test(test_emulator
  test_drive_node.cpp
  test_device_emulator.cpp
  test_drive_sdo.cpp
  test_drive_quirks.cpp
  test_sim_drives_config.cpp
  test_node_scan.cpp
  ${PROJECT_SOURCE_DIR}/daemon/src/allocation_counter.cpp
)
target_include_directories(test_emulator PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
target_link_libraries(test_emulator PRIVATE teleop::emulator_config teleop::sim teleop::drivers)
target_compile_definitions(test_emulator PRIVATE TELEOP_CONFIG_EXAMPLES_DIR="${PROJECT_SOURCE_DIR}/config/examples")

# Issue 12: teleopd's drive client against the emulator's real-drive quirks, one at a time.
teleop_add_test(test_drive_quirks_client test_drive_quirks_client.cpp)
target_link_libraries(test_drive_quirks_client PRIVATE teleop::emulator_config teleop::sim teleop::drivers)
