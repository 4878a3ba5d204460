# Tier 2: the daemon's cycle and the emulated drives in one process over the MemoryBus.
add_executable(test_integration test_daemon_sim.cpp test_two_sides.cpp test_wire_time.cpp test_tare_and_scaling.cpp test_station.cpp ${PROJECT_SOURCE_DIR}/daemon/src/allocation_counter.cpp)
target_include_directories(test_integration PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
target_compile_definitions(test_integration PRIVATE TELEOP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(test_integration PRIVATE teleop::daemon teleop::emulator_config GTest::gtest GTest::gtest_main
  teleop_build_flags)
gtest_discover_tests(test_integration DISCOVERY_TIMEOUT 60 PROPERTIES LABELS integration)

# teleopd scan and sdo (bringup.hpp) on the in-process emulator: built from teleopd's own sources
# (they need the emulator, which teleop::daemon does not link).
add_executable(test_bringup test_bringup.cpp ${PROJECT_SOURCE_DIR}/daemon/src/bringup.cpp
  ${PROJECT_SOURCE_DIR}/daemon/src/bringup_bus.cpp)
target_compile_definitions(test_bringup PRIVATE TELEOP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(test_bringup PRIVATE teleop::daemon teleop::emulator_config GTest::gtest GTest::gtest_main
  teleop_build_flags)
gtest_discover_tests(test_bringup DISCOVERY_TIMEOUT 60 PROPERTIES LABELS integration)

# teleopd as systemd runs it (NOTIFY_SOCKET read by the test): READY=1 only in operation, never
# on a failed start-up; teleopctl stop beside 20 silent control-socket clients.
add_executable(test_teleopd_service test_teleopd_service.cpp)
target_compile_definitions(test_teleopd_service PRIVATE TELEOP_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  TELEOPD_BIN="$<TARGET_FILE:teleopd>" TELEOPCTL_BIN="$<TARGET_FILE:teleopctl>")
target_link_libraries(test_teleopd_service PRIVATE teleop::daemon GTest::gtest GTest::gtest_main teleop_build_flags)
add_dependencies(test_teleopd_service teleopd teleopctl)
gtest_discover_tests(test_teleopd_service DISCOVERY_TIMEOUT 60 PROPERTIES LABELS integration TIMEOUT 60)

# One teleopd per set of buses: a second on the same config is refused, a killed one's lock is not
# in the way (instance_lock.hpp).
add_test(NAME teleopd_instance_lock
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/instance_lock_cli.sh $<TARGET_FILE:teleopd> ${PROJECT_SOURCE_DIR})
set_tests_properties(teleopd_instance_lock PROPERTIES LABELS integration TIMEOUT 120)

# The embedded default for 10 s in real time (wall clock): teleopd's own summary must show no
# allocation and no minor fault in the cycle. The README's 60 s run is the same with 60.
add_executable(fifo_hog fifo_hog.cpp)
target_link_libraries(fifo_hog PRIVATE teleop_build_flags)
add_test(NAME teleopd_realtime_run
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/realtime_run.sh $<TARGET_FILE:teleopd> $<TARGET_FILE:fifo_hog>
          ${PROJECT_SOURCE_DIR}/config/examples/paper-sim.yaml 10)
set_tests_properties(teleopd_realtime_run PROPERTIES LABELS integration TIMEOUT 120 RUN_SERIAL TRUE)
# The tests' teleopd instances take their locks in the build tree, not /run/teleopd: builds that
# run the same config at once (two build dirs, a run by hand) do not refuse each other.
set_tests_properties(teleopd_realtime_run PROPERTIES ENVIRONMENT TELEOPD_LOCK_DIR=${CMAKE_CURRENT_BINARY_DIR}/locks)

add_test(NAME teleopd_check_config
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_config_cli.sh $<TARGET_FILE:teleopd> ${PROJECT_SOURCE_DIR})
set_tests_properties(teleopd_check_config PROPERTIES LABELS integration TIMEOUT 120)

# README: a bad config never touches a bus. Every bad-config corpus file and lab-2dof.yaml without a
# gear_ratio, run: exit 1 with the error, no CAN socket, interface or instance lock (strace).
add_test(NAME teleopd_bad_config_no_bus
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/bad_config_cli.sh $<TARGET_FILE:teleopd> ${PROJECT_SOURCE_DIR})
set_tests_properties(teleopd_bad_config_no_bus PROPERTIES LABELS integration TIMEOUT 120)

# README: an invalid reload (SIGHUP) is refused and the running values stay; teleopctl set's exit
# status and its `key: old → new` notice, accepted and refused; a valid reload as the control.
add_test(NAME teleopd_reload_and_set
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/reload_set_cli.sh $<TARGET_FILE:teleopd> $<TARGET_FILE:teleopctl>
          ${PROJECT_SOURCE_DIR})
set_tests_properties(teleopd_reload_and_set PROPERTIES LABELS integration TIMEOUT 120)

# teleopctl tare over the socket: refused in motion (exit 1, named), applied at rest (exit 0).
add_test(NAME teleopd_tare
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tare_cli.sh $<TARGET_FILE:teleopd> $<TARGET_FILE:teleopctl>
          ${PROJECT_SOURCE_DIR})
set_tests_properties(teleopd_tare PROPERTIES LABELS integration TIMEOUT 120
  ENVIRONMENT TELEOPD_LOCK_DIR=${CMAKE_CURRENT_BINARY_DIR}/locks)

# Outputs that cannot be written: refused at start, or exit status 1 (a trace or candump log on
# /dev/full, a summary on a full tmpfs) and no truncated file.
add_test(NAME teleopd_outputs
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/outputs_cli.sh $<TARGET_FILE:teleopd> ${PROJECT_SOURCE_DIR})
set_tests_properties(teleopd_outputs PROPERTIES LABELS integration TIMEOUT 60 SKIP_RETURN_CODE 77
  ENVIRONMENT TELEOPD_LOCK_DIR=${CMAKE_CURRENT_BINARY_DIR}/locks)

# teleopd --virtual-time: §V moves the slave, creates nothing, reclaims no more than dissipated;
# a still user fails the motion check (its positive control); the same seed, the same figures.
add_test(NAME teleopd_virtual_time
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/virtual_time_cli.sh $<TARGET_FILE:teleopd> ${PROJECT_SOURCE_DIR})
set_tests_properties(teleopd_virtual_time PROPERTIES LABELS integration TIMEOUT 60)

# role master and role slave as two teleopd processes over DDS: both run and exchange,
# a killed slave is a peer-lost stop at the master, a cut link one at both (two_pc_cli.sh; in two
# network namespaces joined by a veth pair when run as root).
add_test(NAME teleopd_two_pc
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/two_pc_cli.sh $<TARGET_FILE:teleopd> ${PROJECT_SOURCE_DIR})
set_tests_properties(teleopd_two_pc PROPERTIES LABELS integration TIMEOUT 120 RUN_SERIAL TRUE)

# teleopctl is built from the control protocol alone (daemon/CMakeLists.txt): it links none of
# the configuration (yaml-cpp), the DDS link (Cyclone DDS) or CAN (libsocketcan).
add_test(NAME teleopctl_links_only_the_protocol
  COMMAND sh -c "ldd \"$0\" >/dev/null && ! ldd \"$0\" | grep -E 'libyaml-cpp|libddsc|libsocketcan'" $<TARGET_FILE:teleopctl>)
set_tests_properties(teleopctl_links_only_the_protocol PROPERTIES LABELS integration)

# teleopd scan and sdo as processes on the in-process emulator: the nodes with identity and modes,
# reads that match the EDS teleop-vcan-sim writes (into a directory it creates), aborts in words,
# refused while a run holds the bus (its pid named), and a held interface lock (bringup_cli.sh).
add_test(NAME teleopd_bringup
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/bringup_cli.sh $<TARGET_FILE:teleopd> $<TARGET_FILE:teleop-vcan-sim>
          ${PROJECT_SOURCE_DIR})
set_tests_properties(teleopd_bringup PROPERTIES LABELS integration TIMEOUT 120)
# teleopctl view in headless Chromium (DevTools protocol): the page's plots fill from the embedded
# default, its tank and reclaim equal teleopctl status's in safe stop, reclaim at most the plant's
# dissipated friction, set only with --allow-set and through the daemon's rule, a subscriber that
# never reads dropped while the page streams on, the last-stop panel against a stand-in status that
# names a last_stop_file; positive controls: no daemon, a value off by 1 mJ, no last_stop_file.
add_test(NAME teleopctl_view_browser
  COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/view_browser.py $<TARGET_FILE:teleopd> $<TARGET_FILE:teleopctl>
          ${PROJECT_SOURCE_DIR})
set_tests_properties(teleopctl_view_browser PROPERTIES LABELS integration TIMEOUT 240 RUN_SERIAL TRUE)
