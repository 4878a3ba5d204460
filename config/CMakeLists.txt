find_package(yaml-cpp REQUIRED)

add_library(teleop_config
  src/control_config.cpp
  src/yaml_reader.cpp
)
add_library(teleop::config ALIAS teleop_config)
set_target_properties(teleop_config PROPERTIES EXPORT_NAME config)
target_include_directories(teleop_config PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(teleop_config PUBLIC teleop::control teleop::sim yaml-cpp PRIVATE $<BUILD_INTERFACE:teleop_build_flags>)
install(TARGETS teleop_config EXPORT teleopTargets)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY examples/ DESTINATION ${CMAKE_INSTALL_DATADIR}/teleopd/examples)
