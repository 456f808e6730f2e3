#include "train/layers.h"

namespace taxel::train {

void Activation::ListActive() {
  binary = true;
  active.clear();
  active_begin.assign(rows() + 1, 0);
  for (size_t r = 0; r < rows(); ++r) {
    const float* v = row(r);
    for (uint32_t i = 0; i < width; ++i) {
      if (v[i] != 0.f) active.push_back(i);
    }
    active_begin[r + 1] = static_cast<uint32_t>(active.size());
  }
}

}  // namespace taxel::train
