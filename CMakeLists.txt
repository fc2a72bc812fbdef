cmake_minimum_required(VERSION 3.20)
project(depaint VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(DEPAINT_NATIVE "Compile for this machine's CPU (-march=native). Results stay bit-identical run to run on one machine; turn off to share binaries across CPUs." ON)
option(DEPAINT_BUILD_TESTS "Build the GoogleTest suite" ON)
option(DEPAINT_BUILD_BENCH "Build the Google Benchmark programs" ON)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
# Optional: with MPI, `depaint train --backend mpi` runs one agent per process (docs/mpi.md).
find_package(MPI COMPONENTS CXX)

add_compile_options(-Wall -Wextra -Wpedantic)
# GCC 12 reports false "maybe-uninitialized" warnings inside Eigen's AVX-512 kernels.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  add_compile_options(-Wno-maybe-uninitialized)
endif()
if(DEPAINT_NATIVE)
  add_compile_options(-march=native)
endif()
# Eigen must not spawn its own threads: we parallelise over agents, and a fixed
# single-threaded GEMM is what keeps results bit-identical for any thread count.
add_compile_definitions(EIGEN_DONT_PARALLELIZE)

add_subdirectory(src)
if(DEPAINT_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(DEPAINT_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
