# Smoke test for vcan-sim/tools/plot_figures.py (teleop-sim traces -> PNG).
# Needs a Python 3 that can import matplotlib (Debian: python3-matplotlib, which
# installs for /usr/bin/python3 only, so a python3 earlier on PATH, e.g. pyenv,
# may lack it). Try the interpreter CMake finds, then the system one; skip the
# test with a warning if none has matplotlib.
find_package(Python3 COMPONENTS Interpreter QUIET)

set(TELEOP_PLOT_PYTHON "")
foreach(candidate IN ITEMS "${Python3_EXECUTABLE}" /usr/bin/python3)
  if(candidate AND EXISTS "${candidate}")
    execute_process(
      COMMAND "${candidate}" -c "import matplotlib"
      RESULT_VARIABLE matplotlib_rc
      OUTPUT_QUIET ERROR_QUIET)
    if(matplotlib_rc EQUAL 0)
      set(TELEOP_PLOT_PYTHON "${candidate}")
      break()
    endif()
  endif()
endforeach()

if(NOT TELEOP_PLOT_PYTHON)
  message(WARNING "plot_figures test skipped: no python3 with matplotlib found "
                  "(install python3-matplotlib)")
  return()
endif()

add_test(NAME plot_figures
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_plot_figures.sh
                 $<TARGET_FILE:teleop-sim>
                 ${PROJECT_SOURCE_DIR}/vcan-sim/tools/plot_figures.py
                 $<TARGET_FILE:teleopd> ${PROJECT_SOURCE_DIR}/config/examples/paper-sim.yaml)
set_tests_properties(plot_figures PROPERTIES
  ENVIRONMENT "PLOT_PYTHON=${TELEOP_PLOT_PYTHON};TELEOPD_LOCK_DIR=${CMAKE_CURRENT_BINARY_DIR}/locks"
  TIMEOUT 120
  LABELS plot)
