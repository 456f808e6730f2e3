// When the values of a spiking graph arrive: a clock is the chain of temporal max-pools
// (window, stride) between a value and the model input. Values on one clock arrive in the same
// time bins, so only they can be joined. Clocks are interned (one id per distinct chain), so a
// graph of any depth costs one entry per pooling step and comparing two clocks is comparing ids.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <tuple>
#include <vector>

namespace taxel {

class TimeClocks {
 public:
  static constexpr uint32_t kEveryBin = 0;  // the model input's clock

  // The clock of values pooled (window, stride) from values on `clock`; a 1/1 pool keeps it.
  uint32_t Pooled(uint32_t clock, uint32_t window, uint32_t stride) {
    if (window == 1 && stride == 1) return clock;
    auto [it, added] = ids_.emplace(std::make_tuple(clock, window, stride), static_cast<uint32_t>(links_.size() + 1));
    if (added) links_.push_back({clock, window, stride});
    return it->second;
  }

  // "every time bin", or the pools in order ("temporal max-pool 5/3, then 2/2 (window/stride)").
  std::string Describe(uint32_t clock) const {
    if (clock == kEveryBin) return "every time bin (no temporal pooling before it)";
    std::vector<const Link*> chain;
    for (uint32_t c = clock; c != kEveryBin; c = links_[c - 1].parent) chain.push_back(&links_[c - 1]);
    std::string text = "temporal max-pool";
    for (size_t i = chain.size(); i-- > 0;) {
      text += (i + 1 == chain.size() ? " " : ", then ") + std::to_string(chain[i]->window) + "/" +
              std::to_string(chain[i]->stride);
    }
    return text + " (window/stride) before it";
  }

 private:
  struct Link {
    uint32_t parent, window, stride;
  };
  std::map<std::tuple<uint32_t, uint32_t, uint32_t>, uint32_t> ids_;
  std::vector<Link> links_;  // clock id c > 0 is links_[c - 1]
};

}  // namespace taxel
