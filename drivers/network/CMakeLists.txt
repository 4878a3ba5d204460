# teleop::dds_link: the master–slave network of issue 14 on Eclipse Cyclone DDS (Debian:
# cyclonedds-dev for the library and its CMake package, cyclonedds-tools for idlc). Its own
# library, so that only what runs a master or slave links Cyclone.
find_package(CycloneDDS 0.10 REQUIRED)

# The topic types from the project's IDL; idlc (C back end, the only one Debian ships) writes
# JointState.{c,h} and Energy.{c,h} into this build directory. `final` as ROS 2's types are.
idlc_generate(TARGET teleop_dds_idl FILES idl/JointState.idl idl/Energy.idl
  INCLUDES ${CMAKE_CURRENT_SOURCE_DIR}/idl DEFAULT_EXTENSIBILITY final)
get_target_property(TELEOP_DDS_IDL_SOURCES teleop_dds_idl INTERFACE_SOURCES)
list(FILTER TELEOP_DDS_IDL_SOURCES INCLUDE REGEX "\\.c$")
# Generated code: not held to the project's warnings.
set_source_files_properties(${TELEOP_DDS_IDL_SOURCES} PROPERTIES COMPILE_OPTIONS "-w")

add_library(teleop_dds_link src/dds_link.cpp ${TELEOP_DDS_IDL_SOURCES})
add_library(teleop::dds_link ALIAS teleop_dds_link)
add_dependencies(teleop_dds_link teleop_dds_idl_generate)
set_target_properties(teleop_dds_link PROPERTIES EXPORT_NAME dds_link)
target_include_directories(teleop_dds_link PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_CURRENT_BINARY_DIR})
find_package(Threads REQUIRED)
target_link_libraries(teleop_dds_link PUBLIC teleop::drivers PRIVATE CycloneDDS::ddsc Threads::Threads
  $<BUILD_INTERFACE:teleop_build_flags>)
install(TARGETS teleop_dds_link EXPORT teleopTargets)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES idl/JointState.idl idl/Energy.idl DESTINATION ${CMAKE_INSTALL_DATADIR}/teleopd/idl)
