teleop_add_test(test_daemon_support
  test_spsc_ring.cpp
  test_latency_histogram.cpp
  test_candump_writer.cpp
  test_trace_writer.cpp
  test_telemetry_worker.cpp
  test_log.cpp
  test_realtime.cpp
  test_control_server.cpp
  test_telemetry_stream.cpp
  test_instance_lock.cpp
  test_teleopctl_render.cpp
  test_errors.cpp
  test_flight_recorder.cpp
  ${PROJECT_SOURCE_DIR}/daemon/src/allocation_counter.cpp
)
target_link_libraries(test_daemon_support PRIVATE teleop::daemon)
target_include_directories(test_daemon_support PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../support)

teleop_add_test(test_daemon_cycle_parts test_safety_supervisor.cpp test_axis_io.cpp test_feedback_collector.cpp
  test_frame_routing.cpp test_stall_account.cpp test_seqlock.cpp ${PROJECT_SOURCE_DIR}/daemon/src/allocation_counter.cpp)
target_link_libraries(test_daemon_cycle_parts PRIVATE teleop::cycle)  # the cycle alone: no configuration

# Issue 11: calibrate's outputs; the fragment is pasted into the examples (read from the source tree).
teleop_add_test(test_calibration_report test_calibration_report.cpp)
target_link_libraries(test_calibration_report PRIVATE teleop::daemon teleop::config)
target_compile_definitions(test_calibration_report PRIVATE TELEOP_CONFIG_EXAMPLES_DIR="${PROJECT_SOURCE_DIR}/config/examples")

# teleopctl view's HTTP parser and --listen (the view's static library, teleopctl's alone).
teleop_add_test(test_view_http test_view_http.cpp)
target_link_libraries(test_view_http PRIVATE teleop_view)
