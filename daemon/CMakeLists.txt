find_package(Threads REQUIRED)

# The control socket's wire format and its client: all that teleopctl links (no configuration,
# CAN, DDS or cycle; a test checks it with ldd).
add_library(teleop_control_protocol src/run_state.cpp src/control_protocol.cpp src/control_client.cpp)
add_library(teleop::control_protocol ALIAS teleop_control_protocol)
set_target_properties(teleop_control_protocol PROPERTIES EXPORT_NAME control_protocol)
target_include_directories(teleop_control_protocol PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(teleop_control_protocol PUBLIC teleop::error PRIVATE $<BUILD_INTERFACE:teleop_build_flags>)
install(TARGETS teleop_control_protocol EXPORT teleopTargets)

# Telemetry, statistics, logging and the control socket's server, and the cycle: the daemon.
# Non-real-time code (see each header) apart from the cycle's part, marked below.
add_library(teleop_daemon
  # --- telemetry, control socket ---
  src/calibration_report.cpp
  src/candump_writer.cpp
  src/control_server.cpp
  src/instance_lock.cpp
  src/latency_histogram.cpp
  src/log.cpp
  src/telemetry_worker.cpp
  src/trace_writer.cpp
  # --- cycle (lead) ---
  src/realtime.cpp
  src/teleoperation.cpp
  src/feedback_collector.cpp
  src/axis_io.cpp
  src/drive_fleet.cpp
  src/safety_supervisor.cpp
  src/stall_account.cpp
)
add_library(teleop::daemon ALIAS teleop_daemon)
set_target_properties(teleop_daemon PROPERTIES EXPORT_NAME daemon)
target_include_directories(teleop_daemon PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(teleop_daemon PUBLIC teleop::control_protocol teleop::control teleop::drivers teleop::dds_link Threads::Threads
  PRIVATE $<BUILD_INTERFACE:teleop_build_flags>)
install(TARGETS teleop_daemon EXPORT teleopTargets)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

add_executable(teleopctl src/teleopctl_main.cpp)
target_link_libraries(teleopctl PRIVATE teleop::control_protocol teleop_build_flags)
install(TARGETS teleopctl RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# --- cycle (lead) ---
target_link_libraries(teleop_daemon PUBLIC teleop::config)
pkg_check_modules(LIBSYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
add_executable(teleopd src/teleopd_main.cpp src/runner.cpp src/virtual_time_run.cpp src/calibration_run.cpp src/allocation_counter.cpp)
target_link_libraries(teleopd PRIVATE teleop::daemon teleop::config teleop::emulator_config PkgConfig::LIBSYSTEMD teleop_build_flags)
# The calibration plot tool: installed beside bin/ (share/teleopd), else this source tree's.
target_compile_definitions(teleopd PRIVATE TELEOP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
install(TARGETS teleopd RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# --- end cycle (lead) ---
