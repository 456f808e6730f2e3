// What Executor::Create derives once from a spiking plan and every stream shares: which graph
// convs run fused with the LIF step that takes their output, and the tables those fused kernels
// read. Internal to the executor.
#pragma once

#include <vector>

#include "executor/kernels.h"

namespace taxel::executor {

struct PreparedSteps {
  // By step: true for a conv whose next step is a LIF reading only its output, run as one
  // kernel (kernels::GraphConvEventsLif); the LIF step then does not run on its own.
  std::vector<bool> fuses_next_lif;
  std::vector<kernels::ReachTable> reach;  // by step; filled for the fused convs
};

}  // namespace taxel::executor
