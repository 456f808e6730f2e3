#include "train/layers.h"

namespace taxel::train {

void Activation::ListActive() {
  binary = true;
  active.clear();
  active_begin.assign(rows() + 1, 0);
  for (size_t r = 0; r < rows(); ++r) {
    const float* v = row(r);
    uint32_t i = 0;
    // Spikes are sparse: skip 16 zeros at a time.
    for (; i + 16 <= width; i += 16) {
      float any = 0.f;
      for (uint32_t j = 0; j < 16; ++j) any = v[i + j] != 0.f ? 1.f : any;
      if (any == 0.f) continue;
      for (uint32_t j = 0; j < 16; ++j) {
        if (v[i + j] != 0.f) active.push_back(i + j);
      }
    }
    for (; i < width; ++i) {
      if (v[i] != 0.f) active.push_back(i);
    }
    active_begin[r + 1] = static_cast<uint32_t>(active.size());
  }
}

}  // namespace taxel::train
