# CPACK_PRE_BUILD_SCRIPTS of packaging.cmake: turns the staged `cmake --install` tree into the
# Debian layout (what moves where and why: packaging.cmake).
set(_root "${CPACK_TEMPORARY_DIRECTORY}")
set(_usr "${_root}${CPACK_PACKAGING_INSTALL_PREFIX}")
if(NOT IS_DIRECTORY "${_usr}/bin")
  message(FATAL_ERROR "stage.cmake: no ${_usr}/bin in the staged tree")
endif()
# move FROM TO (relative to _usr and _root): a staged directory to its Debian place.
macro(_teleop_move from to)
  if(IS_DIRECTORY "${_usr}/${from}")
    get_filename_component(_parent "${_root}/${to}" DIRECTORY)
    file(MAKE_DIRECTORY "${_parent}")
    file(RENAME "${_usr}/${from}" "${_root}/${to}")
  endif()
endmacro()
_teleop_move(etc etc)
_teleop_move(lib/systemd/system lib/systemd/system)
file(GLOB _dev LIST_DIRECTORIES true "${_usr}/include" "${_usr}/lib/cmake" "${_usr}/lib/*/cmake"
  "${_usr}/lib/*.a" "${_usr}/lib/*/*.a")
# teleop-plot-figures (python3, matplotlib) redraws the paper's figures on a development machine;
# a lab PC's package would have to depend on python3 for it (lintian
# python3-script-but-no-python3-dep). `cmake --install` still installs it.
file(REMOVE_RECURSE "${_usr}/lib/systemd" ${_dev} "${_usr}/share/teleopd/teleop-plot-figures")
file(GLOB _libdirs LIST_DIRECTORIES true "${_usr}/lib/*")
foreach(_d IN LISTS _libdirs)  # lib/x86_64-linux-gnu, now empty
  file(GLOB _left "${_d}/*")
  if(IS_DIRECTORY "${_d}" AND NOT _left)
    file(REMOVE_RECURSE "${_d}")
  endif()
endforeach()
foreach(_must IN ITEMS etc/teleopd/teleopd.yaml lib/systemd/system/teleopd.service
    usr/lib/sysusers.d/teleopd.conf usr/share/man/man8/teleopd.8.gz usr/share/teleopd/view/index.html)
  if(NOT EXISTS "${_root}/${_must}")
    message(FATAL_ERROR "stage.cmake: the package would lack /${_must}")
  endif()
endforeach()
