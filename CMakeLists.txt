cmake_minimum_required(VERSION 3.18)
project(taxel VERSION 0.2.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(TAXEL_NATIVE "Tune for the building machine's CPU (-march=native)" ON)
option(TAXEL_BUILD_TESTS "Build the GoogleTest suite" ON)
option(TAXEL_BUILD_BENCH "Build the Google Benchmark suite" ON)
option(TAXEL_FUZZ "Build the fuzz targets as libFuzzer binaries (clang; see fuzz/)" OFF)
set(TAXEL_SANITIZE "" CACHE STRING "Sanitizers for every target, e.g. address,undefined (adds float-cast-overflow)")
option(TAXEL_INSTALL "Install rules and a CMake package (find_package(taxel)) with a pkg-config file" ON)
set(TAXEL_SHARED_DIR "${CMAKE_CURRENT_SOURCE_DIR}/../shared" CACHE PATH
    "Reference data folder (golden cases, EvTouch zips); TAXEL_SHARED_DIR in the environment overrides it at run time")

# Spike thresholds are compared exactly against a float32 PyTorch reference: no FMA contraction,
# no fast-math reassociation, so that a + b*c rounds as the reference rounds it.
add_compile_options(-Wall -Wextra -ffp-contract=off)
if(TAXEL_NATIVE)
  add_compile_options(-march=native)
endif()

if(TAXEL_SANITIZE)
  # Undefined behaviour stops the program (and fails the test) instead of printing and going on.
  set(taxel_sanitizers "${TAXEL_SANITIZE}")
  if(taxel_sanitizers MATCHES "undefined")
    string(APPEND taxel_sanitizers ",float-cast-overflow")
  endif()
  # -O1 and line tables only: sanitized builds are for finding errors, and compile twice as fast.
  add_compile_options(-fsanitize=${taxel_sanitizers} -fno-sanitize-recover=all -fno-omit-frame-pointer -O1 -g1)
  add_link_options(-fsanitize=${taxel_sanitizers})
endif()
if(TAXEL_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "TAXEL_FUZZ needs clang (libFuzzer): CXX=clang++ cmake -DTAXEL_FUZZ=ON ...")
  endif()
  # Coverage for libFuzzer in every library; the fuzz binaries link the fuzzer itself.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

include(GNUInstallDirs)
# The libraries are static; position-independent code lets them go into the Python module (and
# into a user's shared library). Without semantic interposition, calls inside a library still
# inline as they do without -fPIC.
if(NOT DEFINED CMAKE_POSITION_INDEPENDENT_CODE)
  set(CMAKE_POSITION_INDEPENDENT_CODE ON)
endif()
add_compile_options(-fno-semantic-interposition)

find_package(Protobuf REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(ZLIB REQUIRED)
find_package(nanoflann REQUIRED)
find_library(CXSPARSE_LIBRARY NAMES cxsparse REQUIRED)
find_path(CXSPARSE_INCLUDE_DIR NAMES cs.h PATH_SUFFIXES suitesparse REQUIRED)

if(TAXEL_BUILD_TESTS)
  enable_testing()
endif()

add_subdirectory(support)
add_subdirectory(schemas)
add_subdirectory(ir)
add_subdirectory(plan)
add_subdirectory(compiler)
add_subdirectory(executor)
add_subdirectory(train)
add_subdirectory(sim)
add_subdirectory(data)
add_subdirectory(training_runs)
add_subdirectory(tools)
add_subdirectory(cli)
add_subdirectory(examples)
add_subdirectory(fuzz)

# The Python module (taxel); on when pybind11 and the Python headers are found.
# Debian's pybind11, numpy and pytest are installed for the system interpreter; an interpreter
# earlier on PATH (pyenv, conda) would lack them. -DPython3_EXECUTABLE=... picks another.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG QUIET)
if(Python3_FOUND AND pybind11_FOUND)
  set(TAXEL_PYTHON_DEFAULT ON)
else()
  set(TAXEL_PYTHON_DEFAULT OFF)
endif()
option(TAXEL_PYTHON "Build the Python module (pybind11, numpy)" ${TAXEL_PYTHON_DEFAULT})
if(TAXEL_PYTHON)
  add_subdirectory(python)
endif()
if(TAXEL_INSTALL)
  include(cmake/taxel_install.cmake)
endif()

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
  add_subdirectory(tests)
endif()
if(TAXEL_BUILD_BENCH)
  add_subdirectory(bench)
endif()
