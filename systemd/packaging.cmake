# The Debian package: `cmake --build BUILD --target package` -> BUILD/teleopd_<version>_amd64.deb.
#
# It packages what `cmake --install` installs (one set of install rules), then stage.cmake moves
# the staged tree to Debian's places and drops what is for building against the libraries:
#   <prefix>/etc            -> /etc (so /etc/teleopd/teleopd.yaml is a conffile)
#   lib/systemd/system      -> /lib/systemd/system (Debian 12's unit dir; its dpkg does not move
#                              files across the /usr merge yet), lib/sysusers.d -> /usr/lib/sysusers.d
#   include/, lib/*.a, lib/cmake/  dropped: a lab's own project uses `cmake --install` (tests/install)
#   share/teleopd/teleop-plot-figures  dropped: python3 + matplotlib, for a development machine
# The package never starts or enables a unit (debian/postinst): a lab enables teleopd on purpose.
#
# lintian 2.116 (bookworm; .ci/run fails on errors and warnings): no errors, no warnings. The
# infos of `lintian -I --pedantic`, and why each stays:
#   hardening-no-fortify-functions, hardening-no-bindnow: the build does not add
#     -D_FORTIFY_SOURCE=2 / -Wl,-z,now (dpkg-buildflags would); a build-flags decision for the
#     top CMakeLists, not for packaging (PIE, stack protector and RELRO are the compiler's default).
#   binary-has-unneeded-section .comment: CPACK_STRIP_FILES runs plain `strip`; the section holds
#     the compiler's version string only.
#   spelling-error-in-binary ment meant: a false positive on a symbol fragment in the binaries.
#   package-supports-alternative-init-but-no-init.d-script: the service is systemd-only on
#     purpose (Type=notify, watchdog, hardening); there is no sysvinit script.
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME teleopd)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_CONTACT "teleopd maintainers <maintainers@users.noreply.teleopd.example>"
  CACHE STRING "Maintainer: field of the .deb")
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)  # teleopd_<version>_<arch>.deb
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "real-time bilateral telemanipulation daemon (CANopen, 1 kHz)")
# The extended description (CPack puts the summary above as its first line).
set(CPACK_DEBIAN_PACKAGE_DESCRIPTION
  "teleopd reads the master and slave motor controllers of a telemanipulation
setup over SocketCAN (CANopen CiA 402, cyclic synchronous torque) at 1 kHz,
runs an energy-based two-layer controller (a transparency layer and a
passivity layer with an energy tank) and writes the motor torques back.

The package holds the daemon, teleopctl (its control client and live
view in the browser), teleop-vcan-sim (emulated drives on a virtual CAN
bus), teleop-sim (offline simulation), systemd units, systemd-networkd
examples and example configs.")
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
# teleopctl view's plotting library: served from Debian's copy, never fetched (the shared
# libraries' dependencies are added to this by dpkg-shlibdeps).
set(CPACK_DEBIAN_PACKAGE_DEPENDS "libjs-dygraphs")
set(CPACK_STRIP_FILES ON)  # RelWithDebInfo: debug info stays in the build dir, not on lab PCs
set(CPACK_DEBIAN_PACKAGE_GENERATE_SHLIBS OFF)
# Maintainer scripts; conffiles lists /etc/teleopd/teleopd.yaml.
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
  ${CMAKE_CURRENT_LIST_DIR}/debian/postinst ${CMAKE_CURRENT_LIST_DIR}/debian/prerm
  ${CMAKE_CURRENT_LIST_DIR}/debian/postrm ${CMAKE_CURRENT_LIST_DIR}/debian/conffiles)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
set(CPACK_PRE_BUILD_SCRIPTS ${CMAKE_CURRENT_LIST_DIR}/debian/stage.cmake)
# The staged tree is laid out from /, whatever CMAKE_INSTALL_PREFIX the build was configured with.
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_TELEOP_SOURCE_DIR ${CMAKE_CURRENT_LIST_DIR})

# Files only the package has: copyright and changelog (Debian policy 12.5, 12.7).
set(_teleop_deb_doc ${CMAKE_BINARY_DIR}/debian-doc)
add_custom_command(OUTPUT ${_teleop_deb_doc}/changelog.gz
  COMMAND ${CMAKE_COMMAND} -E make_directory ${_teleop_deb_doc}
  COMMAND gzip -9nc ${CMAKE_CURRENT_LIST_DIR}/debian/changelog > ${_teleop_deb_doc}/changelog.gz
  DEPENDS ${CMAKE_CURRENT_LIST_DIR}/debian/changelog VERBATIM)
add_custom_target(teleop_deb_doc ALL DEPENDS ${_teleop_deb_doc}/changelog.gz)
install(FILES ${_teleop_deb_doc}/changelog.gz ${CMAKE_CURRENT_LIST_DIR}/debian/copyright
  DESTINATION ${CMAKE_INSTALL_DOCDIR})
include(CPack)
