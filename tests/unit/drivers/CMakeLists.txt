teleop_add_test(test_drivers
  # --- transport ---
  test_bus_load.cpp
  test_error_frame.cpp
  test_link_control.cpp
  test_memory_bus.cpp
  test_socketcan_bus.cpp
  test_socketcan_vcan.cpp
  # --- CANopen and CiA 402 ---
  test_canopen_codec.cpp
  test_canopen_eds.cpp
  test_canopen_alloc.cpp
  test_canopen_random.cpp
  test_sdo_client.cpp
  test_heartbeat.cpp
  test_cia402.cpp
  test_cia402_quirks.cpp
  test_cia402_units.cpp
  test_force_sensor.cpp
  test_consumed_cob_ids.cpp
  ${PROJECT_SOURCE_DIR}/daemon/src/allocation_counter.cpp
)
target_link_libraries(test_drivers PRIVATE teleop::drivers)
