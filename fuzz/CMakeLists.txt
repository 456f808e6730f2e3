# Fuzz targets, one per parser and one end to end (model text -> compile -> run). Each is
# built as a replay program that runs files once (ctest: the regression corpus, every input
# that ever failed, and the seed corpus) and, with -DTAXEL_FUZZ=ON (clang), as a libFuzzer
# binary: build-fuzz/fuzz/fuzz_<target> fuzz/corpus/<target> -max_total_time=600.
set(taxel_fuzz_targets npy safetensors plan model training_state frames_folder run_folder)
set(taxel_fuzz_libs_npy taxel_support)
set(taxel_fuzz_libs_safetensors taxel_support)
set(taxel_fuzz_libs_plan taxel_executor taxel_plan)
set(taxel_fuzz_libs_model taxel_compiler taxel_executor)
set(taxel_fuzz_libs_training_state taxel_train taxel_compiler)
set(taxel_fuzz_libs_frames_folder taxel_data taxel_ir)
set(taxel_fuzz_libs_run_folder taxel_runs)

foreach(target IN LISTS taxel_fuzz_targets)
  set(libs ${taxel_fuzz_libs_${target}})
  if(TAXEL_FUZZ)
    add_executable(fuzz_${target} ${target}_fuzzer.cc)
    target_link_libraries(fuzz_${target} PRIVATE ${libs})
    target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
    set(built fuzz_${target})
  else()
    add_executable(fuzz_${target}_replay ${target}_fuzzer.cc replay_main.cc)
    target_link_libraries(fuzz_${target}_replay PRIVATE ${libs})
    set(built fuzz_${target}_replay)
    if(TAXEL_BUILD_TESTS)
      add_test(NAME fuzz_regressions_${target}
               COMMAND fuzz_${target}_replay ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${target}
                       ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${target})
      set_tests_properties(fuzz_regressions_${target} PROPERTIES TIMEOUT 120)
    endif()
  endif()
  target_compile_definitions(${built} PRIVATE
    TAXEL_FUZZ_SEED_MODEL="${CMAKE_CURRENT_SOURCE_DIR}/corpus/model/spiking_tiny.pbtxt"
    TAXEL_FUZZ_SEED_STATIC_MODEL="${CMAKE_CURRENT_SOURCE_DIR}/corpus/model/static_tiny.pbtxt")
endforeach()
