# The examples build inside taxel's tree, or on their own against an installed taxel, as a
# robot project would use it:
#   cmake -S examples -B build-examples -DCMAKE_PREFIX_PATH=<taxel's install prefix>
if(CMAKE_CURRENT_SOURCE_DIR STREQUAL CMAKE_SOURCE_DIR)
  cmake_minimum_required(VERSION 3.18)
  project(taxel_examples LANGUAGES CXX)
  set(CMAKE_CXX_STANDARD 17)
  set(CMAKE_CXX_STANDARD_REQUIRED ON)
  # A control loop needs only the executor (neither protobuf nor SuiteSparse).
  find_package(taxel 0.2 CONFIG REQUIRED COMPONENTS executor)
  add_executable(control_loop control_loop.cc)
  target_link_libraries(control_loop PRIVATE taxel::executor)
  # Compiling model files needs the compiler component.
  find_package(taxel 0.2 CONFIG REQUIRED COMPONENTS compiler)
  add_executable(compile_plan compile_plan.cc)
  target_link_libraries(compile_plan PRIVATE taxel::compiler)
  return()
endif()

add_executable(control_loop control_loop.cc)
target_link_libraries(control_loop PRIVATE taxel_executor)
add_executable(compile_plan compile_plan.cc)
target_link_libraries(compile_plan PRIVATE taxel_compiler)
