# Simulated grasp data for the Allegro hand with uSkin (taxel simulate).
add_library(taxel_sim
  hand_kinematics.cc
  skin_layout.cc
  grasp_objects.cc
  grasp_simulator.cc
  dataset_writer.cc)
target_link_libraries(taxel_sim PUBLIC taxel_ir taxel_support taxel_data PRIVATE nlohmann_json::nlohmann_json)
