# Device physics and the paper's experiments (library), and the offline simulator teleop-sim.
# The CiA 402 drive and force-sensor nodes live here too: they need only the drivers.
add_library(teleop_sim
  src/channel_model.cpp
  src/delay_experiment.cpp
  src/experiments.cpp
  src/plant.cpp
  src/drive_node.cpp
  src/drive_sdo.cpp
  src/object_dictionary.cpp
  src/force_sensor_node.cpp
  src/output_directory.cpp
)
add_library(teleop::sim ALIAS teleop_sim)
set_target_properties(teleop_sim PROPERTIES EXPORT_NAME sim)
target_include_directories(teleop_sim PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(teleop_sim PUBLIC teleop::config teleop::control teleop::drivers
  PRIVATE $<BUILD_INTERFACE:teleop_build_flags>)

# The CAN device emulator: built from its own EmulatorSetup, so it needs no config.
add_library(teleop_emulator
  src/device_emulator.cpp
  src/eds_export.cpp
)
add_library(teleop::emulator ALIAS teleop_emulator)
set_target_properties(teleop_emulator PROPERTIES EXPORT_NAME emulator)
target_link_libraries(teleop_emulator PUBLIC teleop::sim teleop::drivers
  PRIVATE $<BUILD_INTERFACE:teleop_build_flags>)

# A teleopd configuration's EmulatorSetup: for teleopd's embedded default and teleop-vcan-sim.
add_library(teleop_emulator_config
  src/emulator_config.cpp
)
add_library(teleop::emulator_config ALIAS teleop_emulator_config)
set_target_properties(teleop_emulator_config PROPERTIES EXPORT_NAME emulator_config)
target_link_libraries(teleop_emulator_config PUBLIC teleop::emulator teleop::config
  PRIVATE $<BUILD_INTERFACE:teleop_build_flags>)

add_executable(teleop-sim src/teleop_sim_main.cpp)
target_link_libraries(teleop-sim PRIVATE teleop::sim teleop::config teleop_build_flags)

# The emulator as its own process on SocketCAN interfaces (tests/vcan, lab set-ups).
add_executable(teleop-vcan-sim src/teleop_vcan_sim_main.cpp)
target_link_libraries(teleop-vcan-sim PRIVATE teleop::emulator_config teleop::sim teleop::config teleop::drivers
  teleop_build_flags)

install(TARGETS teleop_sim teleop_emulator teleop_emulator_config EXPORT teleopTargets)
install(TARGETS teleop-sim teleop-vcan-sim RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(PROGRAMS tools/plot_figures.py DESTINATION ${CMAKE_INSTALL_DATADIR}/teleopd RENAME teleop-plot-figures)
