teleop_add_test(test_drivers
  # --- transport ---
  test_bus_load.cpp
  test_can_schedule.cpp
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
  test_cia402_tables.cpp
  test_cia402_units.cpp
  test_force_sensor.cpp
  test_consumed_cob_ids.cpp
  test_cob_claims.cpp
  ${PROJECT_SOURCE_DIR}/daemon/src/allocation_counter.cpp
)
# The CiA 402 client tests run against the emulator's drive (cia402_bench.hpp): the tests tree is
# above every layer.
target_link_libraries(test_drivers PRIVATE teleop::drivers teleop::sim)

# Issue 14: the DDS link through the real Cyclone DDS (its own executable: only it links Cyclone;
# directly too, to read Cyclone's built-in discovery topic), with a peer process for loopback UDP.
find_package(CycloneDDS 0.10 REQUIRED)
add_executable(dds_link_peer dds_link_peer.cpp)
target_link_libraries(dds_link_peer PRIVATE teleop::dds_link teleop_build_flags)
teleop_add_test(test_dds_link test_dds_link.cpp ${PROJECT_SOURCE_DIR}/daemon/src/allocation_counter.cpp)
target_link_libraries(test_dds_link PRIVATE teleop::dds_link CycloneDDS::ddsc)
target_compile_definitions(test_dds_link PRIVATE TELEOP_DDS_LINK_PEER="$<TARGET_FILE:dds_link_peer>")
add_dependencies(test_dds_link dds_link_peer)
# The naming seen from another process by Cyclone's ddsperf (cyclonedds-tools) and its trace.
add_test(NAME DdsNaming.CycloneDdsperfSeesRos2NamesAndQos
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_dds_naming.sh $<TARGET_FILE:dds_link_peer>)
set_tests_properties(DdsNaming.CycloneDdsperfSeesRos2NamesAndQos PROPERTIES LABELS unit TIMEOUT 60)
