cmake_minimum_required(VERSION 3.25)
project(BedTwin VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(BEDTWIN_TESTS "Build the test suite" ON)
option(BEDTWIN_BENCHMARKS "Build Google Benchmark micro-benchmarks" ON)
# Portable by default: x86-64-v2 runs on every x86-64 machine of this class. ./bedtwin.sh picks
# x86-64-v4 (AVX-512) or x86-64-v3 (AVX2/FMA) when the building CPU has it; -DBEDTWIN_ARCH=native
# is also accepted.
set(BEDTWIN_ARCH "x86-64-v2" CACHE STRING "Value passed to -march")

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

add_compile_options(-Wall -Wextra -Wpedantic)
if(BEDTWIN_ARCH)
  add_compile_options(-march=${BEDTWIN_ARCH})
endif()
if(BEDTWIN_ARCH STREQUAL "x86-64-v4" AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  # GCC 12 warns inside its own avx512fintrin.h (the undefined upper half in
  # _mm512_extractf64x4_pd) wherever Eigen's AVX-512 code is inlined: over a thousand false
  # positives a build.
  add_compile_options(-Wno-maybe-uninitialized)
endif()
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")

find_package(Threads REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)
find_package(spdlog REQUIRED)
find_package(Boost 1.74 REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)

configure_file(cmake/version.h.in ${CMAKE_BINARY_DIR}/generated/bedtwin/version.h @ONLY)
add_library(bedtwin_version INTERFACE)
target_include_directories(bedtwin_version INTERFACE ${CMAKE_BINARY_DIR}/generated)
# The build's identity (version, commit, dirty), which resume points record: bedtwin/build_id.h.
add_custom_target(bedtwin_build_id
  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DOUT=${CMAKE_BINARY_DIR}/generated/bedtwin/build_id.h
          -DVERSION=${PROJECT_VERSION} -P ${PROJECT_SOURCE_DIR}/cmake/build_id.cmake
  BYPRODUCTS ${CMAKE_BINARY_DIR}/generated/bedtwin/build_id.h
  COMMENT "build id")
add_dependencies(bedtwin_version bedtwin_build_id)

add_subdirectory(db)
add_subdirectory(protocol)
add_subdirectory(analysis)
add_subdirectory(solver)
add_subdirectory(server)
add_subdirectory(clients)
add_subdirectory(bench)

if(BEDTWIN_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
