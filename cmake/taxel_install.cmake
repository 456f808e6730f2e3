# Install rules: the taxel CLI, the libraries with their public headers, a CMake package
# (find_package(taxel CONFIG) with imported targets taxel::executor, taxel::compiler, ...) and a
# pkg-config file for the executor. Public headers are kept free of protobuf and SuiteSparse:
# a user of the executor needs neither (nor Eigen, which no public header includes).
include(CMakePackageConfigHelpers)

set(TAXEL_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/taxel CACHE STRING
    "Where the CMake package files are installed, relative to the prefix")
set(taxel_include_root ${CMAKE_INSTALL_INCLUDEDIR}/taxel)

# Components and their targets. executor: run compiled plans (a robot's control loop).
# compiler: read model files and compile them (needs protobuf and SuiteSparse at link time).
# train: train models in memory.
set(taxel_executor_targets taxel_support taxel_plan taxel_executor)
set(taxel_compiler_targets taxel_schemas taxel_ir taxel_compiler)
set(taxel_train_targets taxel_train)
set(taxel_executor_headers support/status.h support/tensor_io.h plan/plan.h plan/plan_io.h executor/executor.h)
set(taxel_compiler_headers ir/model.h ir/defined_op.h ir/model_import.h ir/model_export.h ir/validate.h
    compiler/pipeline.h compiler/passes.h)
# The trainers' public face only: their layers, networks and optimizer stay internal.
set(taxel_train_headers train/trainer.h train/static_trainer.h train/train_options.h train/init.h)

foreach(component executor compiler train)
  string(SUBSTRING ${component} 0 1 first)
  string(TOUPPER ${first} first)
  string(SUBSTRING ${component} 1 -1 rest)
  set(export_set taxel${first}${rest}Targets)
  foreach(target IN LISTS taxel_${component}_targets)
    string(REPLACE "taxel_" "" short ${target})
    set_target_properties(${target} PROPERTIES EXPORT_NAME ${short})
  endforeach()
  install(TARGETS ${taxel_${component}_targets} EXPORT ${export_set}
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT ${component})
  install(EXPORT ${export_set} NAMESPACE taxel:: DESTINATION ${TAXEL_INSTALL_CMAKEDIR} COMPONENT ${component})
  foreach(header IN LISTS taxel_${component}_headers)
    get_filename_component(dir ${header} DIRECTORY)
    install(FILES ${PROJECT_SOURCE_DIR}/${header} DESTINATION ${taxel_include_root}/${dir} COMPONENT ${component})
  endforeach()
endforeach()
install(FILES ${PROJECT_BINARY_DIR}/support/version.h DESTINATION ${taxel_include_root}/support COMPONENT executor)

install(TARGETS taxel RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT cli)

configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/taxelConfig.cmake.in
  ${PROJECT_BINARY_DIR}/taxelConfig.cmake INSTALL_DESTINATION ${TAXEL_INSTALL_CMAKEDIR})
# 0.x releases may break compatibility at a minor version (semantic versioning).
write_basic_package_version_file(${PROJECT_BINARY_DIR}/taxelConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/taxelConfig.cmake ${PROJECT_BINARY_DIR}/taxelConfigVersion.cmake
        DESTINATION ${TAXEL_INSTALL_CMAKEDIR} COMPONENT executor)

configure_file(${PROJECT_SOURCE_DIR}/cmake/taxel.pc.in ${PROJECT_BINARY_DIR}/taxel.pc @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/taxel.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig COMPONENT executor)
