pkg_check_modules(LIBSOCKETCAN REQUIRED IMPORTED_TARGET libsocketcan)

add_library(teleop_drivers
  # --- transport: frames, buses, link control, bus load ---
  src/bus_load.cpp
  src/can_schedule.cpp
  src/can_error.cpp
  src/error_frame.cpp
  src/link_control.cpp
  src/memory_bus.cpp
  src/socketcan_bus.cpp
  src/network_settings.cpp  # the master–slave link's settings (the link: network/)
  # --- CANopen and CiA 402 clients ---
  src/canopen_codec.cpp
  src/canopen_eds.cpp
  src/canopen_eds_write.cpp
  src/canopen_sdo_client.cpp
  src/canopen_sdo_types.cpp
  src/canopen_node_scan.cpp
  src/canopen_heartbeat.cpp
  src/canopen_emcy.cpp
  src/cia402_units.cpp
  src/cia402_cyclic.cpp
  src/cia402_boot_plan.cpp
  src/cia402_drive.cpp
  src/cia402_failure_text.cpp
  src/force_sensor.cpp
)
add_library(teleop::drivers ALIAS teleop_drivers)
set_target_properties(teleop_drivers PROPERTIES EXPORT_NAME drivers LINKER_LANGUAGE CXX)
target_include_directories(teleop_drivers PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(teleop_drivers PUBLIC teleop::error PRIVATE PkgConfig::LIBSOCKETCAN $<BUILD_INTERFACE:teleop_build_flags>)
install(TARGETS teleop_drivers EXPORT teleopTargets)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
# The master–slave DDS link (issue 14): its own library, teleop::dds_link, the only one that links
# Cyclone DDS.
add_subdirectory(network)
