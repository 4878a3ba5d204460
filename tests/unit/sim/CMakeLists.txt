teleop_add_test(test_sim test_plant.cpp test_experiments.cpp)
target_link_libraries(test_sim PRIVATE teleop::sim)
