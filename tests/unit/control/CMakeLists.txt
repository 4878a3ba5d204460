teleop_add_test(test_control
  test_energy_balance.cpp
  test_friction_estimator.cpp
  test_friction_asymmetric.cpp
  test_calibration_fit.cpp
  test_layers.cpp
  test_passivity_layer.cpp
  test_energy_exchange.cpp
  test_joint_walls.cpp
  test_force_tare.cpp
  test_engage_gate.cpp
  ${PROJECT_SOURCE_DIR}/daemon/src/allocation_counter.cpp
)
target_include_directories(test_control PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
target_link_libraries(test_control PRIVATE teleop::control)
