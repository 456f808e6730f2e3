add_library(taxel_executor executor.cc stream.cc kernels.cc kernels_reference.cc
            low_precision_kernels.cc
            static_session.cc static_kernels.cc static_kernels_reference.cc)
target_link_libraries(taxel_executor PUBLIC taxel_plan Threads::Threads PRIVATE $<BUILD_INTERFACE:Eigen3::Eigen>)
