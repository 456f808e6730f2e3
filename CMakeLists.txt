cmake_minimum_required(VERSION 3.18)
project(taxel VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(TAXEL_NATIVE "Tune for the building machine's CPU (-march=native)" ON)
option(TAXEL_BUILD_TESTS "Build the GoogleTest suite" ON)
option(TAXEL_BUILD_BENCH "Build the Google Benchmark suite" ON)
set(TAXEL_SHARED_DIR "${CMAKE_CURRENT_SOURCE_DIR}/../shared" CACHE PATH
    "Reference data folder (golden cases, EvTouch zips); TAXEL_SHARED_DIR in the environment overrides it at run time")

# Spike thresholds are compared exactly against a float32 PyTorch reference: no FMA contraction,
# no fast-math reassociation, so that a + b*c rounds as the reference rounds it.
add_compile_options(-Wall -Wextra -ffp-contract=off)
if(TAXEL_NATIVE)
  add_compile_options(-march=native)
endif()

find_package(Protobuf REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(ZLIB REQUIRED)
find_library(CXSPARSE_LIBRARY NAMES cxsparse REQUIRED)
find_path(CXSPARSE_INCLUDE_DIR NAMES cs.h PATH_SUFFIXES suitesparse REQUIRED)

add_subdirectory(support)
add_subdirectory(schemas)
add_subdirectory(ir)
add_subdirectory(plan)
add_subdirectory(compiler)
add_subdirectory(executor)
add_subdirectory(train)
add_subdirectory(sim)
add_subdirectory(cli)
add_subdirectory(examples)

if(TAXEL_BUILD_TESTS OR TAXEL_BUILD_BENCH)
  # Shared by tests and benchmarks: where the reference material is, and real EvTouch samples.
  add_library(taxel_test_support tests/evtouch_data.cc)
  target_link_libraries(taxel_test_support PUBLIC taxel_support)
  target_compile_definitions(taxel_test_support PUBLIC
    TAXEL_DEFAULT_SHARED_DIR="${TAXEL_SHARED_DIR}"
    TAXEL_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    TAXEL_BINARY_DIR="${PROJECT_BINARY_DIR}")
endif()
if(TAXEL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(TAXEL_BUILD_BENCH)
  add_subdirectory(bench)
endif()
