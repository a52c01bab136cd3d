# One GoogleTest executable per area: tests/<area>/*_test.cpp. Areas without torch link
# cofs_core only. Every test carries the label of its area; tests of parsers of outside
# input also carry "input" (the sanitizer job runs those), slow ones "slow".
find_package(GTest REQUIRED)
include(GoogleTest)
set(COFS_CORE_AREAS core layout data synth render export)
set(COFS_TORCH_AREAS model train sample eval serve)
set(COFS_INPUT_AREAS core layout data render export)
set(COFS_FIXTURES ${CMAKE_CURRENT_SOURCE_DIR}/fixtures)

function(cofs_area_tests area lib)
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/*_test.cpp)
  if(NOT srcs)
    return()
  endif()
  add_executable(test_${area} ${srcs})
  target_compile_options(test_${area} PRIVATE ${COFS_WARNINGS})
  target_compile_definitions(test_${area} PRIVATE COFS_FIXTURES="${COFS_FIXTURES}"
    COFS_SOURCE_DIR="${PROJECT_SOURCE_DIR}" COFS_BINARY_DIR="${PROJECT_BINARY_DIR}")
  target_link_libraries(test_${area} PRIVATE ${lib} GTest::gtest GTest::gtest_main)
  set(labels ${area})
  if(area IN_LIST COFS_INPUT_AREAS)
    list(APPEND labels input)
  endif()
  gtest_discover_tests(test_${area} PROPERTIES LABELS "${labels}" DISCOVERY_TIMEOUT 60
    TEST_PREFIX "${area}.")
endfunction()

foreach(area ${COFS_CORE_AREAS})
  cofs_area_tests(${area} cofs_core)
endforeach()
if(COFS_WITH_TORCH)
  foreach(area ${COFS_TORCH_AREAS})
    cofs_area_tests(${area} cofs)
  endforeach()
endif()
