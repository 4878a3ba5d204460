find_package(yaml-cpp REQUIRED)

# The installed default (examples/teleopd.yaml) is also compiled in, so that teleopd without a
# file and /etc/teleopd/teleopd.yaml are the same configuration.
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/examples/teleopd.yaml TELEOPD_DEFAULT_YAML)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS examples/teleopd.yaml)
configure_file(src/default_config.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/default_config.cpp @ONLY)

add_library(teleop_config
  src/calibration_section.cpp
  src/can_schedule.cpp
  src/control_config.cpp
  src/network_section.cpp
  src/plant_model.cpp
  src/teleopd_config.cpp
  src/describe.cpp
  src/drive_setup.cpp
  src/reload.cpp
  src/required_keys.cpp
  src/rules.cpp
  src/sim_drives.cpp
  src/station_inputs.cpp
  src/yaml_reader.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/default_config.cpp
)
add_library(teleop::config ALIAS teleop_config)
set_target_properties(teleop_config PROPERTIES EXPORT_NAME config)
target_include_directories(teleop_config PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# yaml-cpp is private: the public headers are free of YAML (the reader is src/yaml_reader.hpp).
target_link_libraries(teleop_config PUBLIC teleop::control teleop::drivers
  PRIVATE yaml-cpp $<BUILD_INTERFACE:teleop_build_flags>)
install(TARGETS teleop_config EXPORT teleopTargets)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY examples/ DESTINATION ${CMAKE_INSTALL_DATADIR}/teleopd/examples)
install(FILES examples/teleopd.yaml DESTINATION ${CMAKE_INSTALL_SYSCONFDIR}/teleopd)
