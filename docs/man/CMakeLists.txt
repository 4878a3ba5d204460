# Man pages: teleopd(8), teleopctl(1), teleop-vcan-sim(1), teleop-sim(1), teleopd.yaml(5).
# Rendered (version; teleopd.yaml(5) takes its key table from `teleopd --list-keys`) and
# compressed as Debian policy wants them (gzip -9n), then installed under share/man.
set(_pages teleopd.8 teleopctl.1 teleop-vcan-sim.1 teleop-sim.1 teleopd.yaml.5)
set(_outputs "")
foreach(page IN LISTS _pages)
  string(REGEX REPLACE ".*\\." "" section ${page})
  set(src ${CMAKE_CURRENT_SOURCE_DIR}/${page})
  set(deps "")
  if(NOT EXISTS ${src})
    set(src ${src}.in)
    set(deps teleopd)
  endif()
  set(out ${CMAKE_CURRENT_BINARY_DIR}/${page})
  add_custom_command(OUTPUT ${out}.gz
    COMMAND ${CMAKE_COMMAND} -DIN=${src} -DOUT=${out} -DVERSION=${PROJECT_VERSION}
      -DTELEOPD=$<TARGET_FILE:teleopd> -P ${CMAKE_CURRENT_SOURCE_DIR}/render.cmake
    COMMAND gzip -9nf ${out}
    DEPENDS ${src} ${CMAKE_CURRENT_SOURCE_DIR}/render.cmake ${deps} VERBATIM)
  list(APPEND _outputs ${out}.gz)
  install(FILES ${out}.gz DESTINATION ${CMAKE_INSTALL_MANDIR}/man${section})
endforeach()
add_custom_target(teleop_man_pages ALL DEPENDS ${_outputs})
