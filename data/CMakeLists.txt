# Data sets behind the trainers and `taxel run`: EvTouch sample folders, the taxel-frames reader
# (its layout constants shared with the simulator's writer), binding frames to a model's inputs,
# and the held-out validation split.
add_library(taxel_data sample_set.cc training_data.cc validation_split.cc frame_dataset.cc frame_binding.cc)
target_link_libraries(taxel_data PUBLIC taxel_support taxel_ir taxel_plan PRIVATE nlohmann_json::nlohmann_json)
