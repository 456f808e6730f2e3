#include "tools/synaptic_ops.h"

#include <algorithm>

namespace taxel::tools {
namespace {

// Taxels within `hops` of each source taxel along P's nonzeros (rows = targets), by a bounded
// breadth-first search per source: O(sum of the reaches), where multiplying out P^k would cost
// the nonzeros of every power.
std::vector<uint32_t> ReachThroughSparseP(const plan::GraphConvOp& conv) {
  const uint32_t n = conv.nodes;
  // Columns of P (targets of each source), skipping stored zeros (a taxel of degree 0).
  std::vector<uint32_t> column_begin(n + 1, 0), targets;
  for (uint32_t i = 0; i < n; ++i) {
    for (uint32_t e = conv.propagation.row_begin[i]; e < conv.propagation.row_begin[i + 1]; ++e) {
      if (conv.propagation.value[e] != 0.f) ++column_begin[conv.propagation.column[e] + 1];
    }
  }
  for (uint32_t j = 0; j < n; ++j) column_begin[j + 1] += column_begin[j];
  targets.resize(column_begin[n]);
  std::vector<uint32_t> fill(column_begin.begin(), column_begin.end() - 1);
  for (uint32_t i = 0; i < n; ++i) {
    for (uint32_t e = conv.propagation.row_begin[i]; e < conv.propagation.row_begin[i + 1]; ++e) {
      if (conv.propagation.value[e] != 0.f) targets[fill[conv.propagation.column[e]]++] = i;
    }
  }
  std::vector<uint32_t> reach(n), seen_by(n, UINT32_MAX), frontier, next;
  for (uint32_t j = 0; j < n; ++j) {
    frontier.assign(1, j);
    seen_by[j] = j;
    uint32_t count = 1;  // P^0 = I: the taxel itself
    for (uint32_t hop = 0; hop < conv.hops && !frontier.empty(); ++hop) {
      next.clear();
      for (uint32_t from : frontier) {
        for (uint32_t e = column_begin[from]; e < column_begin[from + 1]; ++e) {
          const uint32_t to = targets[e];
          if (seen_by[to] == j) continue;
          seen_by[to] = j;
          next.push_back(to);
          ++count;
        }
      }
      frontier.swap(next);
    }
    reach[j] = count;
  }
  return reach;
}

// From the dense columns of P^0 .. P^K the compiler stored.
std::vector<uint32_t> ReachThroughHopColumns(const plan::GraphConvOp& conv) {
  const uint32_t n = conv.nodes, stride = conv.padded_nodes();
  std::vector<uint32_t> reach(n, 0);
  for (uint32_t j = 0; j < n; ++j) {
    for (uint32_t i = 0; i < n; ++i) {
      bool any = false;
      for (uint32_t k = 0; k <= conv.hops && !any; ++k) any = conv.hop_columns[(size_t{k} * n + j) * stride + i] != 0.f;
      reach[j] += any;
    }
  }
  return reach;
}

// From the folded operator (row j * in + q: what the event adds to output i * out + c): the
// output taxels any of its channels' rows touches.
std::vector<uint32_t> ReachThroughEventColumns(const plan::GraphConvOp& conv) {
  const uint32_t n = conv.nodes, ci = conv.in_channels, co = conv.out_channels;
  std::vector<uint32_t> reach(n, 0);
  for (uint32_t j = 0; j < n; ++j) {
    for (uint32_t i = 0; i < n; ++i) {
      bool any = false;
      for (uint32_t q = 0; q < ci && !any; ++q) {
        const float* out = conv.event_columns.data() + (size_t{j} * ci + q) * n * co + size_t{i} * co;
        any = std::any_of(out, out + co, [](float v) { return v != 0.f; });
      }
      reach[j] += any;
    }
  }
  return reach;
}

// Events per input (taxel, channel) per sample, after max-pooling over time when the conv reads
// its input through a window (what a fused pool+conv consumes).
std::vector<double> EventsPerInput(const float* samples, const std::vector<int64_t>& shape, uint32_t window,
                                   uint32_t stride) {
  const size_t count = static_cast<size_t>(shape[0]);
  const size_t width = static_cast<size_t>(shape[1] * shape[2]);
  const size_t t_bins = static_cast<size_t>(shape[3]);
  std::vector<double> events(width, 0.0);
  for (size_t s = 0; s < count; ++s) {
    for (size_t i = 0; i < width; ++i) {
      const float* x = samples + (s * width + i) * t_bins;
      for (size_t start = 0; start + window <= t_bins; start += stride) {
        events[i] += std::any_of(x + start, x + start + window, [](float v) { return v != 0.f; });
      }
    }
  }
  for (double& e : events) e /= static_cast<double>(count);
  return events;
}

}  // namespace

std::vector<uint32_t> ConvReach(const plan::GraphConvOp& conv) {
  if (conv.propagation.row_begin.size() == size_t{conv.nodes} + 1) return ReachThroughSparseP(conv);
  if (!conv.hop_columns.empty()) return ReachThroughHopColumns(conv);
  if (!conv.event_columns.empty()) return ReachThroughEventColumns(conv);
  return std::vector<uint32_t>(conv.nodes, conv.nodes);  // no operator stored: assume every taxel
}

Expected<SynapticOps> CountSynapticOps(const executor::Executor& exec, const float* samples,
                                       const std::vector<int64_t>& batch_shape) {
  const plan::Plan& plan = exec.plan();
  executor::BatchOptions options;
  options.trace = true;
  auto result = exec.RunBatch(samples, batch_shape, options);
  if (!result.ok()) return result.status();
  const double count = static_cast<double>(batch_shape[0]);
  SynapticOps ops;
  // Events per sample on each value feeding the current step: the model input's until a LIF has
  // run (computed per conv, for its pooling window), then that LIF's spikes per neuron.
  std::vector<double> spikes_per_neuron;
  bool after_lif = false;
  for (size_t i = 0; i < plan.steps.size(); ++i) {
    const plan::Step& step = plan.steps[i];
    const double steps = step.time_steps_out;
    if (const auto* conv = std::get_if<plan::GraphConvOp>(&step.op)) {
      const std::vector<double> events =
          after_lif ? spikes_per_neuron : EventsPerInput(samples, batch_shape, conv->pool_window, conv->pool_stride);
      const std::vector<uint32_t> reach = ConvReach(*conv);
      const uint32_t ci = conv->in_channels, co = conv->out_channels;
      for (uint32_t j = 0; j < conv->nodes; ++j) {
        const double fan_out = static_cast<double>(reach[j]) * co;  // per event at (j, q)
        ops.dense += steps * ci * fan_out;
        for (uint32_t q = 0; q < ci && size_t{j} * ci + q < events.size(); ++q) {
          ops.event_driven += events[size_t{j} * ci + q] * fan_out;
        }
      }
    } else if (const auto* linear = std::get_if<plan::LinearOp>(&step.op)) {
      ops.dense += steps * static_cast<double>(linear->in_features) * linear->out_features;
      double spikes_in = 0;
      if (after_lif) {
        for (double s : spikes_per_neuron) spikes_in += s;
      } else {  // a linear layer on the model's own events (flattened)
        for (double e : EventsPerInput(samples, batch_shape, 1, 1)) spikes_in += e;
      }
      ops.event_driven += spikes_in * linear->out_features;
    }
    if (std::holds_alternative<plan::LifOp>(step.op)) {
      const std::vector<uint32_t>& counts = result->trace[i].spike_counts;  // [batch][width]
      spikes_per_neuron.assign(step.out_width, 0.0);
      double spikes = 0;
      for (size_t e = 0; e < counts.size(); ++e) {
        spikes_per_neuron[e % step.out_width] += counts[e] / count;
        spikes += counts[e];
      }
      after_lif = true;
      ops.spike_rates.push_back({step.name, spikes / count / (steps * step.out_width)});
    }
  }
  return ops;
}

}  // namespace taxel::tools
