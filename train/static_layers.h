// Trainable layers of static (one frame per sample) models. They reuse TrainLayer with one step
// per sample: a value is [batch][width], a per-taxel value node-major [taxels][channels] in a row.
// Products go through dense_math.h, cut so that any thread count gives the same bits.
#pragma once

#include <memory>
#include <string>

#include "ir/model.h"
#include "train/layers.h"

namespace taxel::train {

// HypergraphConv or GcnConv: Y = G (X Theta^T) + b per sample, G from build_graph_operators
// (its factored form when it has one). `conv` is the IR layer's kind, whose operator is built.
std::unique_ptr<TrainLayer> MakeGraphConv(const std::string& name, const ir::LayerKind& conv,
                                          bool needs_input_gradient);
// A fully connected layer on real-valued rows, Y = X W^T + b, with Eigen products.
std::unique_ptr<TrainLayer> MakeDenseLinear(const std::string& name, const ir::Linear& linear,
                                            bool needs_input_gradient);
std::unique_ptr<TrainLayer> MakeRelu(const std::string& name);
std::unique_ptr<TrainLayer> MakeSigmoid(const std::string& name);
// The max over each group of `ratio` consecutive features; the gradient goes to the first
// maximum of each group, as torch.max's backward sends it.
std::unique_ptr<TrainLayer> MakeFeatureMaxPool(const std::string& name, uint32_t ratio);

}  // namespace taxel::train
