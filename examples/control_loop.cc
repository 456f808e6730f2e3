// A robot's control loop with taxel: load a compiled plan once, create one stream, then feed it
// one time bin of taxel events per tick and read the running prediction. Nothing allocates per
// tick. Here the ticks replay a recorded EvTouch sample (.npy, [taxels, channels, T]).
//
//   build/examples/control_loop model.plan sample.npy
#include <cstdio>
#include <vector>

#include "executor/executor.h"
#include "support/tensor_io.h"

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: %s PLAN SAMPLE.npy\n", argv[0]);
    return 2;
  }
  auto executor = taxel::executor::Executor::Load(argv[1]);
  if (!executor.ok()) {
    std::fprintf(stderr, "error: %s\n", executor.status().message().c_str());
    return 1;
  }
  auto sample = taxel::ReadNpy(argv[2]);
  if (!sample.ok()) {
    std::fprintf(stderr, "error: %s\n", sample.status().message().c_str());
    return 1;
  }
  const taxel::plan::InputSpec& in = executor->plan().inputs[0];
  if (sample->shape != std::vector<int64_t>{in.taxels, in.channels, in.time_bins}) {
    std::fprintf(stderr, "error: %s: expected shape %s, found %s\n", argv[2],
                 taxel::ShapeToString({in.taxels, in.channels, in.time_bins}).c_str(),
                 taxel::ShapeToString(sample->shape).c_str());
    return 1;
  }
  std::vector<float> bins(sample->data.size());
  taxel::executor::ToTimeMajor(sample->data.data(), in.width(), in.time_bins, bins.data());

  taxel::executor::Stream stream = executor->NewStream();  // the only allocation
  for (uint32_t t = 0; t < in.time_bins; ++t) {
    // In a robot: read the sensor's events for this tick into a [taxel][channel] buffer.
    const taxel::Status status = stream.Push(bins.data() + size_t{t} * in.width(), in.width());
    if (!status.ok()) {
      std::fprintf(stderr, "error: %s\n", status.message().c_str());
      return 1;
    }
    if ((t + 1) % 50 == 0 || t + 1 == in.time_bins) {
      const uint32_t c = stream.predicted_class();
      std::printf("bin %3u: class %u (score %.3f)\n", t + 1, c, stream.scores()[c]);
    }
  }
  return 0;
}
