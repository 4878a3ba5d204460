teleop_add_test(test_config test_teleopd_config.cpp test_can_schedule_config.cpp test_bad_configs.cpp test_calibration_config.cpp test_drive_setup.cpp
  test_network_config.cpp test_station_inputs.cpp)
target_link_libraries(test_config PRIVATE teleop::config)
# The corpus and the examples are read from the source tree.
target_compile_definitions(test_config PRIVATE
  TELEOP_CONFIG_BAD_DIR="${CMAKE_CURRENT_SOURCE_DIR}/bad"
  TELEOP_CONFIG_EXAMPLES_DIR="${PROJECT_SOURCE_DIR}/config/examples")
# The corpus cases are read at run time, but ctest learns their names at build time (post-build
# discovery): relink, and so rediscover, when the table changes.
set_property(TARGET test_config APPEND PROPERTY LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bad/expected.txt)
