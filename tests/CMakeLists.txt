# One GoogleTest executable per area: tests/<area>/*_test.cpp. Areas without torch link
# cofs_core only. Every test carries the label of its area; tests of parsers of outside
# input also carry "input" (the sanitizer job runs those), slow ones "slow".
find_package(GTest REQUIRED)
include(GoogleTest)
set(COFS_CORE_AREAS core layout data synth render export)
set(COFS_TORCH_AREAS model train sample eval serve cli dist)  # cli, dist: run the built `cofs`
set(COFS_INPUT_AREAS core layout data render export)
set(COFS_FIXTURES ${CMAKE_CURRENT_SOURCE_DIR}/fixtures)

# tests/<area>/*_test.cpp -> test_<area>; tests/<area>/*_slow_test.cpp -> test_<area>_slow
# (label "slow": still run in CI, but can be left out with ctest -LE slow).
function(cofs_test_executable name area lib srcs extra_label)
  add_executable(${name} ${srcs})
  target_compile_options(${name} PRIVATE ${COFS_WARNINGS})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE COFS_FIXTURES="${COFS_FIXTURES}"
    COFS_SOURCE_DIR="${PROJECT_SOURCE_DIR}" COFS_BINARY_DIR="${PROJECT_BINARY_DIR}")
  target_link_libraries(${name} PRIVATE ${lib} GTest::gtest GTest::gtest_main)
  set(labels ${area} ${extra_label})
  if(area IN_LIST COFS_INPUT_AREAS)
    list(APPEND labels input)
  endif()
  # Tests are found by scanning the sources (TEST / TEST_F; no parameterised tests), so
  # that each gets the labels at configure time.
  gtest_add_tests(TARGET ${name} SOURCES ${srcs} TEST_PREFIX "${area}." TEST_LIST found)
  set_tests_properties(${found} PROPERTIES LABELS "${labels}" TIMEOUT 1200)
endfunction()

function(cofs_area_tests area lib)
  file(GLOB all CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/*_test.cpp)
  file(GLOB slow CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/*_slow_test.cpp)
  set(fast ${all})
  if(slow)
    list(REMOVE_ITEM fast ${slow})
  endif()
  if(fast)
    cofs_test_executable(test_${area} ${area} ${lib} "${fast}" "")
  endif()
  if(slow)
    cofs_test_executable(test_${area}_slow ${area} ${lib} "${slow}" slow)
  endif()
endfunction()

foreach(area ${COFS_CORE_AREAS})
  cofs_area_tests(${area} cofs_core)
endforeach()
if(COFS_WITH_TORCH)
  foreach(area ${COFS_TORCH_AREAS})
    cofs_area_tests(${area} cofs)
  endforeach()
  if(TARGET test_cli)
    target_compile_definitions(test_cli PRIVATE COFS_CLI_MALLOC="${COFS_CLI_MALLOC}")
  endif()
  foreach(t test_cli test_dist test_dist_slow)
    if(TARGET ${t})
      add_dependencies(${t} cofs_cli)
    endif()
  endforeach()
endif()
