add_library(taxel_compiler
  cxsparse.cc
  expand_defined_ops.cc
  materialize_graph.cc
  kd_tree_graphs.cc
  normalize_graph.cc
  fold_batch_norm.cc
  fuse_pool_into_conv.cc
  choose_conv_order.cc
  materialize_hypergraphs.cc
  build_graph_operators.cc
  choose_propagation.cc
  fuse_epilogue.cc
  lint_model.cc
  lower_to_plan.cc
  plan_memory.cc
  quantize_weights.cc
  pipeline.cc)
target_include_directories(taxel_compiler PRIVATE ${CXSPARSE_INCLUDE_DIR})
# nanoflann is header-only: BUILD_INTERFACE keeps it out of the installed package, whose users
# link the compiled k-d tree code and never need the header.
target_link_libraries(taxel_compiler PUBLIC taxel_ir taxel_plan
                      PRIVATE ${CXSPARSE_LIBRARY} $<BUILD_INTERFACE:nanoflann::nanoflann>
                      $<BUILD_INTERFACE:Eigen3::Eigen>)
