add_library(taxel_plan csr.cc plan_io.cc plan_check.cc)
target_link_libraries(taxel_plan PUBLIC taxel_support)
