find_package(benchmark REQUIRED)
add_executable(bench_control_step bench_control_step.cpp)
target_link_libraries(bench_control_step PRIVATE teleop::control benchmark::benchmark teleop_build_flags)
