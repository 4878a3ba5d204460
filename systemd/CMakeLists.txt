# systemd units, the sysusers.d snippet and systemd-networkd examples.
#
# The units name /usr/bin/teleopd and /usr/bin/teleop-vcan-sim: they are written for a package
# installed with CMAKE_INSTALL_PREFIX=/usr (Debian's layout). With another prefix, override
# ExecStart= in a drop-in (systemctl edit teleopd).
#
# Unit directory: relative to the prefix by default (lib/systemd/system, so that a staged
# install such as DESTDIR or --prefix /tmp/x stays inside the stage). To follow the system's
# systemd instead: -DTELEOP_SYSTEMD_UNITDIR=$(pkg-config --variable=systemdsystemunitdir systemd)
set(TELEOP_SYSTEMD_UNITDIR "lib/systemd/system" CACHE STRING "Where to install the systemd units")
set(TELEOP_SYSUSERSDIR "lib/sysusers.d" CACHE STRING "Where to install the sysusers.d snippet")

install(FILES teleopd.service teleopd-vcan-sim.service DESTINATION ${TELEOP_SYSTEMD_UNITDIR})
install(FILES teleopd.sysusers.conf DESTINATION ${TELEOP_SYSUSERSDIR} RENAME teleopd.conf)
# Examples only: copying them to /etc/systemd/network is the lab's decision (names, bitrate).
install(FILES 80-vcan0.netdev 80-vcan0.network 80-can0.network
  DESTINATION ${CMAKE_INSTALL_DOCDIR}/examples)
# The units' Documentation=file:///usr/share/doc/teleopd/README.md.
install(FILES ${PROJECT_SOURCE_DIR}/README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})

if(TELEOP_BUILD_TESTS)
  enable_testing()  # harmless if the top level already did; needed if it does so after us
  find_program(TELEOP_SYSTEMD_ANALYZE systemd-analyze)
  if(TELEOP_SYSTEMD_ANALYZE)
    add_test(NAME systemd_verify_units COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/verify-units)
    set_tests_properties(systemd_verify_units PROPERTIES LABELS unit TIMEOUT 60)
  else()
    message(STATUS "systemd-analyze not found: the unit files are not checked (install package systemd)")
  endif()
endif()
