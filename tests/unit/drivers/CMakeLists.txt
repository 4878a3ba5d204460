teleop_add_test(test_drivers
  # --- transport ---
  # --- CANopen and CiA 402 ---
)
target_link_libraries(test_drivers PRIVATE teleop::drivers)
