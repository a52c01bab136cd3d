# Benchmarks (Google Benchmark): bench/<name>_bench.cpp -> bench_<name>. Speed claims are
# ratios against a baseline run in the same process, never timed assertions in tests.
file(GLOB bench_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
foreach(src ${bench_srcs})
  get_filename_component(name ${src} NAME_WE)
  string(REGEX REPLACE "_bench$" "" name ${name})
  add_executable(bench_${name} ${src})
  target_link_libraries(bench_${name} PRIVATE cofs benchmark::benchmark)
endforeach()
