# cofs: Controllable Furniture layout Synthesis (COFS) in C++.
# Two libraries: cofs_core (no torch: layout, data, synth, render, export, core) and
# cofs (torch: model, train, sample, eval, serve). Sources are globbed by area so that
# adding a file to src/<area>/ needs no edit here.
cmake_minimum_required(VERSION 3.18)
project(cofs LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(COFS_SANITIZE "Build with ASan + UBSan" OFF)
option(COFS_FUZZ "Build libFuzzer targets (clang only)" OFF)
option(COFS_TESTS "Build tests" ON)
option(COFS_BENCH "Build benchmarks" ON)
option(COFS_WITH_TORCH "Build the torch part (model, train, sample, eval, CLI)" ON)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

set(COFS_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wno-unused-parameter)
if(COFS_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
elseif(COFS_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(PkgConfig REQUIRED)
find_package(ZLIB REQUIRED)
find_package(PNG REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(spdlog REQUIRED)
find_package(fmt REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(Boost REQUIRED)
find_package(TinyGLTF REQUIRED)
# Debian ships tinyobjloader "2rc10", which fails any version check: ask for none. It has a
# float and a double library (the latter defines TINYOBJLOADER_USE_DOUBLE): link only one.
find_package(tinyobjloader REQUIRED)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)

file(GLOB_RECURSE COFS_CORE_SOURCES CONFIGURE_DEPENDS
  src/core/*.cpp src/layout/*.cpp src/data/*.cpp src/synth/*.cpp src/render/*.cpp src/export/*.cpp)
add_library(cofs_core STATIC ${COFS_CORE_SOURCES})
# Boost.Geometry's rescale policy trips one -Wmaybe-uninitialized in its own headers.
file(GLOB COFS_BOOST_GEOMETRY_USERS CONFIGURE_DEPENDS src/layout/*.cpp)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  set_source_files_properties(${COFS_BOOST_GEOMETRY_USERS} PROPERTIES COMPILE_OPTIONS -Wno-maybe-uninitialized)
endif()
target_include_directories(cofs_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_options(cofs_core PRIVATE ${COFS_WARNINGS})
target_link_libraries(cofs_core PUBLIC
  ZLIB::ZLIB PNG::PNG nlohmann_json::nlohmann_json spdlog::spdlog fmt::fmt yaml-cpp
  Boost::headers TinyGLTF::TinyGLTF tinyobjloader::tinyobjloader PkgConfig::CAIRO ${CMAKE_DL_LIBS})

if(COFS_WITH_TORCH)
  find_package(Torch REQUIRED)
  pkg_check_modules(HTTPLIB IMPORTED_TARGET cpp-httplib)
  file(GLOB_RECURSE COFS_TORCH_SOURCES CONFIGURE_DEPENDS
    src/runtime/*.cpp src/model/*.cpp src/train/*.cpp src/sample/*.cpp src/eval/*.cpp src/serve/*.cpp
    src/dist/*.cpp)
  add_library(cofs STATIC ${COFS_TORCH_SOURCES})
  # Distributed training on c10d Gloo, when this LibTorch ships its headers (Debian's and
  # the official builds do); without them cofs trains in one process only.
  find_file(COFS_GLOO_HEADER torch/csrc/distributed/c10d/ProcessGroupGloo.hpp PATHS ${TORCH_INCLUDE_DIRS} NO_DEFAULT_PATH)
  find_file(COFS_GLOO_LIB_HEADER gloo/algorithm.h PATHS ${TORCH_INCLUDE_DIRS} /usr/include NO_DEFAULT_PATH)
  if(COFS_GLOO_HEADER AND COFS_GLOO_LIB_HEADER)
    set_source_files_properties(src/dist/communicator.cpp PROPERTIES COMPILE_DEFINITIONS "COFS_WITH_GLOO;USE_C10D_GLOO")
    message(STATUS "cofs: distributed training on c10d Gloo")
  else()
    message(STATUS "cofs: no c10d Gloo headers in this LibTorch: single-process training only")
  endif()
  target_compile_options(cofs PRIVATE ${COFS_WARNINGS})
  target_link_libraries(cofs PUBLIC cofs_core torch)
  # at::parallel_for is inline: without -fopenmp in the file that calls it, its OpenMP
  # pragma is dropped and it runs on one thread (the torch target does not add the flag).
  # LibTorch itself runs on the same libgomp.
  find_package(OpenMP COMPONENTS CXX)
  if(OpenMP_CXX_FOUND)
    set_source_files_properties(src/model/packed_linear.cpp src/model/attention_rows.cpp src/model/layers.cpp src/train/parallel_grad.cpp PROPERTIES COMPILE_OPTIONS "${OpenMP_CXX_FLAGS}")
    target_link_libraries(cofs PUBLIC OpenMP::OpenMP_CXX)
  endif()
  if(HTTPLIB_FOUND)
    target_link_libraries(cofs PUBLIC PkgConfig::HTTPLIB)
  endif()

  file(GLOB COFS_APP_SOURCES CONFIGURE_DEPENDS apps/cofs/*.cpp)
  add_executable(cofs_cli ${COFS_APP_SOURCES})
  set_target_properties(cofs_cli PROPERTIES OUTPUT_NAME cofs RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
  target_compile_options(cofs_cli PRIVATE ${COFS_WARNINGS})
  target_link_libraries(cofs_cli PRIVATE cofs CLI11::CLI11)
  # tcmalloc (Debian's libgoogle-perftools-dev) as the executable's malloc: with glibc's,
  # the sampler's activations, a little larger at every refresh, grew the heap around the
  # holes they left (batch-64 sampling of the paper network peaked at 774 MiB RSS, with
  # tcmalloc 499 MiB, at the same speed; README, issue 9). Not with the sanitizers.
  option(COFS_TCMALLOC "link the cofs executable with tcmalloc_minimal when it is installed" ON)
  set(COFS_CLI_MALLOC glibc)  # what the executable reports (tests/cli checks it)
  if(COFS_TCMALLOC AND NOT COFS_SANITIZE AND NOT COFS_FUZZ)
    find_library(COFS_TCMALLOC_LIB NAMES tcmalloc_minimal)
    if(COFS_TCMALLOC_LIB)
      # --no-as-needed: nothing calls tcmalloc by name, it replaces malloc.
      target_link_libraries(cofs_cli PRIVATE "-Wl,--push-state,--no-as-needed" ${COFS_TCMALLOC_LIB} "-Wl,--pop-state")
      set(COFS_CLI_MALLOC tcmalloc)
      message(STATUS "cofs: the cofs executable allocates with ${COFS_TCMALLOC_LIB}")
    else()
      message(STATUS "cofs: no tcmalloc_minimal (libgoogle-perftools-dev): glibc malloc")
    endif()
  endif()
endif()

if(COFS_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(COFS_BENCH AND COFS_WITH_TORCH)
  find_package(benchmark QUIET)
  if(benchmark_FOUND)
    add_subdirectory(bench)
  endif()
endif()
if(COFS_FUZZ)
  add_subdirectory(fuzz)
endif()
