teleop_add_test(test_sim test_plant.cpp test_experiments.cpp)
target_link_libraries(test_sim PRIVATE teleop::sim)

# The CAN device emulator; allocation_counter.cpp replaces operator new for the zero-allocation tests.
teleop_add_test(test_emulator
  test_drive_node.cpp
  test_device_emulator.cpp
  ${PROJECT_SOURCE_DIR}/daemon/src/allocation_counter.cpp
)
target_include_directories(test_emulator PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
target_link_libraries(test_emulator PRIVATE teleop::emulator_config teleop::sim teleop::drivers)
