add_library(teleop_control
  src/bilateral_controller.cpp
  src/energy_balance.cpp
  src/friction_estimator.cpp
  src/parameter_error.cpp
  src/passivity_layer.cpp
  src/transparency_layer.cpp
  src/velocity_estimator.cpp
)
add_library(teleop::control ALIAS teleop_control)
set_target_properties(teleop_control PROPERTIES EXPORT_NAME control)
target_include_directories(teleop_control PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(teleop_control PUBLIC Eigen3::Eigen PRIVATE $<BUILD_INTERFACE:teleop_build_flags>)
install(TARGETS teleop_control EXPORT teleopTargets)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
