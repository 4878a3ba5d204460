# Tier 2: the daemon's cycle and the emulated drives in one process over the MemoryBus.
add_executable(test_integration test_daemon_sim.cpp ${PROJECT_SOURCE_DIR}/tests/support/allocation_counter.cpp)
target_include_directories(test_integration PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
target_compile_definitions(test_integration PRIVATE TELEOP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(test_integration PRIVATE teleop::daemon teleop::emulator GTest::gtest GTest::gtest_main
  teleop_build_flags)
gtest_discover_tests(test_integration DISCOVERY_TIMEOUT 60 PROPERTIES LABELS integration)
