find_package(benchmark REQUIRED)
find_package(GTest REQUIRED)  # golden_case.h uses gtest's EXPECT macros

# Synthetic skins of any size, in memory, for the scale benchmarks.
add_library(taxel_synthetic_skin synthetic_skin.cc)
target_link_libraries(taxel_synthetic_skin PUBLIC taxel_ir)

add_executable(taxel_bench kernels_bench.cc models_bench.cc train_bench.cc static_bench.cc
            static_train_bench.cc scale_bench.cc synaptic_floor_bench.cc)
target_link_libraries(taxel_bench PRIVATE taxel_synthetic_skin taxel_compiler taxel_executor taxel_train taxel_test_support
                      benchmark::benchmark benchmark::benchmark_main GTest::gtest Eigen3::Eigen)
