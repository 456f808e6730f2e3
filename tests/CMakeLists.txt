find_package(GTest REQUIRED)
include(GoogleTest)

# One test executable per layer; each sees the source tree (models/) and the shared folder.
function(taxel_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} taxel_test_support GTest::gtest GTest::gtest_main)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

taxel_test(support_tests SOURCES support/tensor_io_test.cc support/safetensors_test.cc LIBS taxel_support nlohmann_json::nlohmann_json)
taxel_test(golden_tests SOURCES golden_parity_test.cc static_golden_test.cc LIBS taxel_compiler taxel_executor nlohmann_json::nlohmann_json)
taxel_test(ir_tests SOURCES ir/import_test.cc ir/validate_test.cc ir/static_validate_test.cc ir/graph_edit_test.cc LIBS taxel_ir)
taxel_test(plan_tests SOURCES plan/plan_io_test.cc plan/plan_check_test.cc LIBS taxel_plan)
taxel_test(compiler_tests
  SOURCES
    compiler/materialize_graph_test.cc
    compiler/normalize_graph_test.cc
    compiler/fold_batch_norm_test.cc
    compiler/fuse_pool_into_conv_test.cc
    compiler/choose_conv_order_test.cc
    compiler/shipped_models_test.cc
    compiler/static_operators_test.cc
    compiler/static_lowering_test.cc
    compiler/lint_model_test.cc
  LIBS taxel_compiler taxel_executor taxel_train)
taxel_test(executor_tests SOURCES executor/kernels_test.cc executor/stream_test.cc executor/branches_test.cc executor/static_kernels_test.cc executor/static_tag_conv_test.cc
           executor/low_precision_test.cc LIBS taxel_compiler taxel_executor)
taxel_test(real_data_tests SOURCES real_data_test.cc LIBS taxel_compiler taxel_executor)
taxel_test(cli_tests SOURCES cli/cli_test.cc cli/train_cli_test.cc cli/static_cli_test.cc cli/static_train_cli_test.cc
           cli/hostile_input_test.cc cli/precision_cli_test.cc LIBS taxel_support taxel_plan nlohmann_json::nlohmann_json)
add_dependencies(cli_tests taxel control_loop)
taxel_test(training_protocol_tests SOURCES data/validation_split_test.cc runs/curves_svg_test.cc runs/slurm_array_test.cc
           LIBS taxel_runs)
taxel_test(synaptic_ops_tests SOURCES tools/synaptic_ops_test.cc tools/confusion_svg_test.cc LIBS taxel_tools)
# Its own binary: it replaces the global operator new.
taxel_test(cheb_conv_tests SOURCES executor/cheb_conv_test.cc LIBS taxel_compiler taxel_executor taxel_train)
taxel_test(no_allocation_tests SOURCES executor/no_allocation_test.cc LIBS taxel_compiler taxel_executor)

taxel_test(train_tests
  SOURCES
    train/golden_training_test.cc
    train/gradients_test.cc
    train/branches_training_test.cc
    train/fused_kernels_test.cc
    train/trainer_test.cc
    train/training_options_test.cc
    train/static_training_test.cc
    train/static_golden_gradients_test.cc
  LIBS taxel_train taxel_compiler taxel_executor nlohmann_json::nlohmann_json)

taxel_test(taxel_sim_test
  SOURCES
    sim/hand_kinematics_test.cc
    sim/grasp_objects_test.cc
    sim/grasp_simulator_test.cc
    data/frame_dataset_test.cc
  LIBS taxel_sim taxel_data nlohmann_json::nlohmann_json)
add_dependencies(taxel_sim_test taxel)

# Installs into a fresh prefix and builds examples/ against it as an outside project.
if(TAXEL_INSTALL AND TAXEL_PYTHON)
  add_test(NAME install_outside_project
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install/outside_project_test.sh ${PROJECT_BINARY_DIR}
                   ${PROJECT_SOURCE_DIR} ${Python3_EXECUTABLE})
  set_tests_properties(install_outside_project PROPERTIES TIMEOUT 600)
endif()

# Every command block of README.md (and the marked ones of docs/), run in a scratch copy of the
# source tree as a reader would run them.
set(taxel_docs_python "${Python3_EXECUTABLE}")
if(NOT taxel_docs_python)
  set(taxel_docs_python python3)
endif()
add_test(NAME documentation_commands
         COMMAND ${taxel_docs_python} ${CMAKE_CURRENT_SOURCE_DIR}/docs/check_commands.py ${PROJECT_SOURCE_DIR}
                 ${PROJECT_BINARY_DIR})
set_tests_properties(documentation_commands PROPERTIES TIMEOUT 900 SKIP_RETURN_CODE 77)

# A sweep through a real one-node Slurm on this machine (skipped without slurm-wlm, munge or
# root). Serial: it runs its own daemons and fills both CPUs.
add_test(NAME slurm_sweep COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/slurm/slurm_sweep_test.sh $<TARGET_FILE:taxel>)
set_tests_properties(slurm_sweep PROPERTIES TIMEOUT 900 SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)
