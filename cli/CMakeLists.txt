# The taxel command: option parsing and printing over the libraries.
add_library(taxel_cli_lib report_error.cc compile_command.cc run_command.cc inspect_command.cc bench_command.cc
            train_command.cc sweep_command.cc init_command.cc run_static.cc bench_static.cc simulate_command.cc)
target_link_libraries(taxel_cli_lib PUBLIC taxel_tools taxel_runs taxel_data taxel_sim CLI11::CLI11
                      nlohmann_json::nlohmann_json)

add_executable(taxel main.cc)
target_link_libraries(taxel PRIVATE taxel_cli_lib)
