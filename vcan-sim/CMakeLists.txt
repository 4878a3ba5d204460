# Device physics and the paper's experiments (library), and the offline simulator teleop-sim.
add_library(teleop_sim
  src/experiments.cpp
  src/plant.cpp
)
add_library(teleop::sim ALIAS teleop_sim)
set_target_properties(teleop_sim PROPERTIES EXPORT_NAME sim)
target_include_directories(teleop_sim PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(teleop_sim PUBLIC teleop::control PRIVATE $<BUILD_INTERFACE:teleop_build_flags>)

add_executable(teleop-sim src/teleop_sim_main.cpp)
target_link_libraries(teleop-sim PRIVATE teleop::sim teleop::config teleop_build_flags)

install(TARGETS teleop_sim EXPORT teleopTargets)
install(TARGETS teleop-sim RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(PROGRAMS tools/plot_figures.py DESTINATION ${CMAKE_INSTALL_DATADIR}/teleopd RENAME teleop-plot-figures)
