#include <algorithm>
#include <limits>

#include "compiler/lower_to_plan.h"

namespace taxel::compiler {

void AssignBuffers(plan::Plan& plan) {
  const size_t inputs = plan.inputs.size();
  std::vector<size_t> last_use(plan.num_values(), 0);
  for (size_t i = 0; i < plan.steps.size(); ++i) {
    for (uint32_t v : plan.steps[i].operands) last_use[v] = std::max(last_use[v], i);
  }
  last_use[plan.output] = std::numeric_limits<size_t>::max();
  plan.buffer_floats.clear();
  std::vector<int64_t> holder;  // by buffer: the value it holds, -1 when free
  for (size_t i = 0; i < plan.steps.size(); ++i) {
    plan::Step& step = plan.steps[i];
    for (size_t b = 0; b < holder.size(); ++b) {
      if (holder[b] >= 0 && last_use[static_cast<size_t>(holder[b])] < i) holder[b] = -1;
    }
    // Best fit among free buffers; else grow the largest free one; else a new buffer.
    int64_t best = -1, largest = -1;
    for (size_t b = 0; b < holder.size(); ++b) {
      if (holder[b] >= 0) continue;
      const uint32_t size = plan.buffer_floats[b];
      if (size >= step.out_width && (best < 0 || size < plan.buffer_floats[static_cast<size_t>(best)])) best = static_cast<int64_t>(b);
      if (largest < 0 || size > plan.buffer_floats[static_cast<size_t>(largest)]) largest = static_cast<int64_t>(b);
    }
    if (best < 0) best = largest;
    if (best < 0) {
      best = static_cast<int64_t>(holder.size());
      holder.push_back(-1);
      plan.buffer_floats.push_back(0);
    }
    const size_t b = static_cast<size_t>(best);
    plan.buffer_floats[b] = std::max(plan.buffer_floats[b], step.out_width);
    holder[b] = static_cast<int64_t>(inputs + i);
    step.buffer = static_cast<uint32_t>(b);
  }
}

}  // namespace taxel::compiler
