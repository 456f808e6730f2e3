add_library(taxel_train
  activation.cc
  augment.cc
  tag_conv_layer.cc
  batch_norm_layer.cc
  lif_layer.cc
  linear_layer.cc
  linear_input_gradient.cc
  time_layers.cc
  layer_graph.cc
  defined_layer.cc
  network.cc
  init.cc
  adam.cc
  trainer.cc
  training_state.cc
  dense_math.cc
  graph_conv_layer.cc
  dense_linear_layer.cc
  static_elementwise_layers.cc
  static_network.cc
  static_trainer.cc
  static_training_state.cc
  worker_pool.cc)
# Eigen is header-only and in no installed header: it stays out of the installed link interface.
target_link_libraries(taxel_train PUBLIC taxel_ir taxel_plan taxel_executor Threads::Threads $<BUILD_INTERFACE:Eigen3::Eigen> PRIVATE taxel_compiler)
# Training has no float32 reference to match bit for bit (the golden forward is checked at the
# spike-count level, with margins of 1e-6), so its kernels may fuse multiply-adds. A plan and
# input still give the same numbers every run: the same instructions run in the same order.
target_compile_options(taxel_train PRIVATE -ffp-contract=fast)
# Except the LIF update, which keeps the reference's float order ((v * decay) * (1 - s)) + I so
# that the training forward spikes where PyTorch does.
set_source_files_properties(lif_layer.cc PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
# Adam's square roots are of non-negative moments: without errno they vectorize (the same
# correctly rounded results, lane by lane).
set_source_files_properties(adam.cc PROPERTIES COMPILE_OPTIONS -fno-math-errno)
