add_library(taxel_train
  activation.cc
  tag_conv_layer.cc
  batch_norm_layer.cc
  lif_layer.cc
  linear_layer.cc
  time_layers.cc
  network.cc
  init.cc
  adam.cc
  trainer.cc
  training_state.cc)
target_link_libraries(taxel_train PUBLIC taxel_ir PRIVATE taxel_compiler)
