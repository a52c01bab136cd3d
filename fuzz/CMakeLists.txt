# libFuzzer targets, one per parser of outside input: fuzz/<name>_fuzz.cpp -> fuzz_<name>.
# Build with clang: -DCOFS_FUZZ=ON -DCOFS_WITH_TORCH=OFF -DCMAKE_CXX_COMPILER=clang++-14.
file(GLOB fuzz_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_fuzz.cpp)
foreach(src ${fuzz_srcs})
  get_filename_component(name ${src} NAME_WE)
  string(REGEX REPLACE "_fuzz$" "" name ${name})
  add_executable(fuzz_${name} ${src})
  target_compile_options(fuzz_${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(fuzz_${name} PRIVATE cofs_core)
endforeach()
