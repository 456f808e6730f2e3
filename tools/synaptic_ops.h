// Synaptic operations a spiking plan needs per sample, for `taxel bench`: what an event-driven
// implementation adds (weights touched because an event or spike arrived) against a dense one
// (every synapse at every time step).
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "executor/executor.h"
#include "plan/plan.h"
#include "support/status.h"

namespace taxel::tools {

struct SynapticOps {
  double event_driven = 0, dense = 0;  // per sample
  std::vector<std::pair<std::string, double>> spike_rates;  // per LIF step: spikes / (neuron * step)
};

// For each input taxel j of a TAGConv, the output taxels one event at j reaches: the union of
// the nonzeros of column j of P^0 .. P^K, i.e. the taxels within K hops of j.
std::vector<uint32_t> ConvReach(const plan::GraphConvOp& conv);

// Runs `samples` ([count, taxels, channels, T]) through the plan with tracing and counts, per
// sample: an input event at taxel j, channel q of a TAGConv adds reach(j) x out_channels
// weights; a spike into a linear layer adds out_features. Convs after the first are fed the
// previous LIF's per-neuron spike counts (an upper bound when the conv pools its input).
Expected<SynapticOps> CountSynapticOps(const executor::Executor& exec, const float* samples,
                                       const std::vector<int64_t>& batch_shape);

}  // namespace taxel::tools
