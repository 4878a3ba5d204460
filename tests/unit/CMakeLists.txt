add_subdirectory(control)
add_subdirectory(sim)
add_subdirectory(drivers)
