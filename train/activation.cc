#include "train/layers.h"

#include "executor/kernels.h"

namespace taxel::train {

void Activation::ListActive() {
  binary = true;
  // Room for every entry, kept between calls (the list of row r is only as long as its spikes).
  if (active.size() < values.size()) active.resize(values.size());
  active_begin.assign(rows() + 1, 0);
  for (size_t r = 0; r < rows(); ++r) {
    active_begin[r + 1] = active_begin[r] + kernels::GatherActive(row(r), width, active.data() + active_begin[r]);
  }
}

}  // namespace taxel::train
