// For each static graph conv: which form of G to apply (factored, explicit sparse, dense) and
// whether Theta goes first, by a multiply-add count per sample. The X Theta^T product costs the
// same either way; what differs is how many channels G propagates (out if Theta goes first, in
// otherwise) and how many operator entries each channel touches.
#include <cstdio>

#include "compiler/passes.h"

namespace taxel::compiler {
namespace {

ir::GraphOperator* OperatorOf(ir::Layer& layer, uint32_t& in, uint32_t& out) {
  if (auto* h = std::get_if<ir::HypergraphConv>(&layer.kind)) {
    in = h->in_channels, out = h->out_channels;
    return h->op ? &*h->op : nullptr;
  }
  if (auto* g = std::get_if<ir::GcnConv>(&layer.kind)) {
    in = g->in_channels, out = g->out_channels;
    return g->op ? &*g->op : nullptr;
  }
  return nullptr;
}

std::string Format(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

}  // namespace

PropagationCosts EstimatePropagationCosts(const ir::GraphOperator& op, uint32_t in_channels,
                                          uint32_t out_channels, const PropagationCostModel& model) {
  PropagationCosts costs;
  costs.channels = std::min(in_channels, out_channels);
  const double n = op.nodes, c = costs.channels;
  costs.gemm = n * in_channels * out_channels * model.dense_multiply_add;
  costs.factored = op.factorable
                       ? static_cast<double>(op.left.nonzeros() + op.right.nonzeros()) * c * model.sparse_multiply_add
                       : -1;
  costs.sparse = static_cast<double>(op.g.nonzeros()) * c * model.sparse_multiply_add;
  costs.dense = n <= model.max_dense_nodes ? n * n * c * model.dense_multiply_add : -1;
  return costs;
}

Status ChoosePropagation(ir::Model& model, const PropagationCostModel& cost_model,
                         std::optional<ir::PropagationForm> force_form, std::optional<bool> force_theta_first,
                         PassLog& log) {
  for (ir::Layer& layer : model.layers) {
    uint32_t in = 0, out = 0;
    ir::GraphOperator* op = OperatorOf(layer, in, out);
    if (op == nullptr) {
      if (std::holds_alternative<ir::HypergraphConv>(layer.kind) || std::holds_alternative<ir::GcnConv>(layer.kind)) {
        return Status::Error("choose_propagation: layer '" + layer.name + "': operator not built");
      }
      continue;
    }
    const PropagationCosts costs = EstimatePropagationCosts(*op, in, out, cost_model);
    ir::PropagationForm form = ir::PropagationForm::kSparse;
    double best = costs.sparse;
    if (costs.factored >= 0 && costs.factored <= best) form = ir::PropagationForm::kFactored, best = costs.factored;
    if (costs.dense >= 0 && costs.dense < best) form = ir::PropagationForm::kDense, best = costs.dense;
    op->theta_first = out <= in;
    std::string how = "cost";
    if (force_form) {
      if (*force_form == ir::PropagationForm::kFactored && !op->factorable) {
        return Status::Error("layer '" + layer.name + "': the factored form needs a hypergraph operator; "
                             "a GCN operator has only the sparse and dense forms");
      }
      if (*force_form == ir::PropagationForm::kDense && costs.dense < 0) {
        return Status::Error("layer '" + layer.name + "': a dense operator of " + std::to_string(op->nodes) +
                             " nodes is over the " + std::to_string(cost_model.max_dense_nodes) + "-node limit");
      }
      form = *force_form;
      how = "forced";
    }
    if (force_theta_first) op->theta_first = *force_theta_first;
    op->form = form;
    log.push_back("choose_propagation: " + layer.name + ": " + ir::PropagationFormName(form) + " (" + how +
                  "), Theta " + (op->theta_first ? "first: G (X Theta^T)" : "after: (G X) Theta^T") +
                  "; multiply-adds per sample: X Theta^T " + Format(costs.gemm) + ", propagation of " +
                  std::to_string(costs.channels) + " channels: factored " +
                  (costs.factored < 0 ? std::string("n/a") : Format(costs.factored)) + ", sparse " +
                  Format(costs.sparse) + ", dense " + (costs.dense < 0 ? std::string("n/a") : Format(costs.dense)) +
                  "; G nonzeros " + std::to_string(op->g.nonzeros()) +
                  (op->factorable ? ", factors " + std::to_string(op->left.nonzeros() + op->right.nonzeros()) : ""));
  }
  return Status::Ok();
}

}  // namespace taxel::compiler
