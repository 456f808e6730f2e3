# Training runs: the run folder (identity, resumable state, checkpoints, summary), the epoch
# loop (one for both families) with their metrics and curves, `taxel train` as a call, and the sweep.
add_library(taxel_runs progress.cc curves_svg.cc run_folder.cc epoch_loop.cc spiking_run.cc static_run.cc train_request.cc sweep.cc
            sweep_tables.cc
            slurm_sweep.cc)
target_link_libraries(taxel_runs PUBLIC taxel_data taxel_train taxel_ir nlohmann_json::nlohmann_json Threads::Threads)
