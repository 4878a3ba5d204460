find_package(GTest REQUIRED)
include(GoogleTest)

# Unit tests: no I/O, no clocks. One executable per library keeps link times short.
function(teleop_add_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE GTest::gtest GTest::gtest_main teleop_build_flags)
  # tests/support (test helpers) and the allocation counter's header (daemon/, header-only use).
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests/support ${PROJECT_SOURCE_DIR}/daemon/include)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)
endfunction()

add_subdirectory(unit)
if(TARGET teleop::daemon)
  add_subdirectory(integration)
endif()

if(TELEOP_BUILD_BENCHMARKS)
  add_subdirectory(benchmark)
endif()
add_subdirectory(plot)

# The layering of the top-level parts, on the include graph (docs/design.md "Layers").
add_test(NAME layering COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/layering/check_layers.py ${PROJECT_SOURCE_DIR})
set_tests_properties(layering PROPERTIES LABELS static)
# Every pointer into docs/design.md (design.md and a quoted section title) names a section that exists; the
# self-test shows that a pointer to a missing one fails.
add_test(NAME doc_references COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/layering/check_doc_references.py ${PROJECT_SOURCE_DIR})
add_test(NAME doc_references_self_test COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/layering/check_doc_references.py --self-test)
set_tests_properties(doc_references doc_references_self_test PROPERTIES LABELS static)
# One owner per CANopen object (issue 24): no raw object index outside canopen/objects.hpp. It runs
# its positive control first (a temporary file with a literal must fail); the second test runs the
# checker on such a file alone and expects the failure.
add_test(NAME object_literals
  COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/layering/check_object_literals.py ${PROJECT_SOURCE_DIR})
set_tests_properties(object_literals PROPERTIES LABELS static)
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/object_literal_control.cpp "constexpr unsigned kStatusword = 0x6041;\n")
add_test(NAME object_literals_positive_control
  COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/layering/check_object_literals.py --file
          ${CMAKE_CURRENT_BINARY_DIR}/object_literal_control.cpp)
set_tests_properties(object_literals_positive_control PROPERTIES LABELS static WILL_FAIL TRUE)
