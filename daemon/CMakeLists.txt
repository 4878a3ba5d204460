find_package(Threads REQUIRED)

# The control socket's wire format and its client: all that teleopctl links (no configuration,
# CAN, DDS or cycle; a test checks it with ldd).
add_library(teleop_control_protocol src/run_state.cpp src/control_protocol.cpp src/control_client.cpp)
add_library(teleop::control_protocol ALIAS teleop_control_protocol)
set_target_properties(teleop_control_protocol PROPERTIES EXPORT_NAME control_protocol)
target_include_directories(teleop_control_protocol PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# teleop::control for the station's states (control/engage_gate.hpp), shown by status.
target_link_libraries(teleop_control_protocol PUBLIC teleop::error teleop::control PRIVATE $<BUILD_INTERFACE:teleop_build_flags>)
install(TARGETS teleop_control_protocol EXPORT teleopTargets)

# The cycle: the real-time code of one 1 kHz period (Teleoperation and its parts, the controller
# seam and its three modes, stall accounting). It takes its own TeleoperationParams, links no
# configuration (no config, no yaml-cpp; tests/layering checks that it includes none).
add_library(teleop_cycle
  src/teleoperation.cpp
  src/teleoperation_setup.cpp
  src/pair_cycle.cpp
  src/side_cycle.cpp
  src/calibration_cycle.cpp
  src/peer_messages.cpp
  src/stop_message.cpp
  src/cycle_sample.cpp
  src/feedback_collector.cpp
  src/bus_timeline.cpp
  src/drive_torque_check.cpp
  src/axis_io.cpp
  src/drive_fleet.cpp
  src/safety_supervisor.cpp
  src/stall_account.cpp
  src/station_input.cpp
  src/flight_recorder.cpp
)
add_library(teleop::cycle ALIAS teleop_cycle)
set_target_properties(teleop_cycle PROPERTIES EXPORT_NAME cycle)
target_include_directories(teleop_cycle PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(teleop_cycle PUBLIC teleop::control_protocol teleop::control teleop::drivers teleop::dds_link
  PRIVATE $<BUILD_INTERFACE:teleop_build_flags>)
install(TARGETS teleop_cycle EXPORT teleopTargets)

# The daemon's support, not real-time (see each header): telemetry, statistics, logging, the
# control socket's server, real-time set-up, instance lock, the calibration report, and the glue
# from a configuration to the cycle's parameters (teleoperation_params).
add_library(teleop_daemon
  src/calibration_report.cpp
  src/candump_writer.cpp
  src/control_server.cpp
  src/flight_recorder_file.cpp
  src/instance_lock.cpp
  src/latency_histogram.cpp
  src/log.cpp
  src/realtime.cpp
  src/telemetry_stream.cpp
  src/sim_bus.cpp
  src/telemetry_worker.cpp
  src/teleoperation_params.cpp
  src/trace_writer.cpp
)
add_library(teleop::daemon ALIAS teleop_daemon)
set_target_properties(teleop_daemon PROPERTIES EXPORT_NAME daemon)
target_include_directories(teleop_daemon PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(teleop_daemon PUBLIC teleop::cycle teleop::control_protocol teleop::config Threads::Threads
  PRIVATE $<BUILD_INTERFACE:teleop_build_flags>)
install(TARGETS teleop_daemon EXPORT teleopTargets)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

# teleopctl view's HTTP server and page: teleopctl's alone (no library of the daemon or the cycle
# links it). A static library so that the unit tests reach its HTTP parser.
add_library(teleop_view STATIC src/view/http.cpp src/view/view_server.cpp)
target_include_directories(teleop_view PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(teleop_view PUBLIC teleop::control_protocol PRIVATE teleop_build_flags)
# The page's files: installed beside bin/ (share/teleopd/view), else this source tree's.
target_compile_definitions(teleop_view PRIVATE TELEOP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
install(DIRECTORY view/ DESTINATION ${CMAKE_INSTALL_DATADIR}/teleopd/view)

add_executable(teleopctl src/teleopctl_main.cpp)
target_link_libraries(teleopctl PRIVATE teleop::control_protocol teleop_view teleop_build_flags)
install(TARGETS teleopctl RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# --- cycle (lead) ---
pkg_check_modules(LIBSYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
add_executable(teleopd src/teleopd_main.cpp src/bringup.cpp src/bringup_bus.cpp src/runner.cpp src/virtual_time_run.cpp src/calibration_run.cpp src/allocation_counter.cpp)
target_link_libraries(teleopd PRIVATE teleop::daemon teleop::config teleop::emulator_config PkgConfig::LIBSYSTEMD teleop_build_flags)
# The calibration plot tool: installed beside bin/ (share/teleopd), else this source tree's.
target_compile_definitions(teleopd PRIVATE TELEOP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
install(TARGETS teleopd RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# --- end cycle (lead) ---
