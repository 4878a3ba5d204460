# teleop::error: the root exception (teleop/error.hpp) and the JSON text writer (teleop/json.hpp), header-only and std-only. It has its own
# include root so that drivers/ can link it without seeing control/'s headers: control and drivers
# both throw it and neither may depend on the other (docs/design.md, layer table).
add_library(teleop_error INTERFACE)
add_library(teleop::error ALIAS teleop_error)
set_target_properties(teleop_error PROPERTIES EXPORT_NAME error)
target_include_directories(teleop_error INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/error/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
install(TARGETS teleop_error EXPORT teleopTargets)
install(DIRECTORY error/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

add_library(teleop_control
  src/bilateral_controller.cpp
  src/calibration_controller.cpp
  src/calibration_fit.cpp
  src/engage_gate.cpp
  src/energy_exchange.cpp
  src/energy_balance.cpp
  src/force_tare.cpp
  src/friction_estimator.cpp
  src/joint_walls.cpp
  src/load_model.cpp
  src/parameter_error.cpp
  src/passivity_layer.cpp
  src/side_controller.cpp
  src/transparency_layer.cpp
  src/velocity_estimator.cpp
)
add_library(teleop::control ALIAS teleop_control)
set_target_properties(teleop_control PROPERTIES EXPORT_NAME control)
target_include_directories(teleop_control PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(teleop_control PUBLIC Eigen3::Eigen teleop::error PRIVATE $<BUILD_INTERFACE:teleop_build_flags>)
install(TARGETS teleop_control EXPORT teleopTargets)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
