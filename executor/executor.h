// The executor: loads a plan and runs it, in batches or one time bin at a time. It sees only
// plan/ (never the model format or the compiler).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "plan/plan.h"
#include "support/status.h"

namespace taxel::kernels {
struct PackedWeights;
}  // namespace taxel::kernels

namespace taxel::executor {

// Fully connected weights of a static plan, packed once by Executor::Create (by step; empty
// for other steps).
using PackedSteps = std::vector<kernels::PackedWeights>;

// One sample in the EvTouch layout [taxels*channels][T] (time last) to the bins a Stream takes,
// [T][taxels*channels]; `bins` holds width*time_bins floats.
void ToTimeMajor(const float* sample, uint32_t width, uint32_t time_bins, float* bins);

// Per-sample running state for a robot's control loop. Created once; Push never allocates.
class Stream {
 public:
  // Feeds one time bin: taxels*channels values, taxel-major (value [taxel][channel]).
  Status Push(const float* bin, size_t size);
  // Push without its checks, for bins already known to hold taxels*channels values (and only
  // 0/1 for a binary-spike plan), e.g. validated once for a whole recording.
  void PushUnchecked(const float* bin);
  // Scores so far (spike rates over the steps seen, or per-class votes); updated by Push.
  const std::vector<float>& scores();
  uint32_t predicted_class();  // argmax of scores(); the lowest index on ties
  void Reset();
  uint64_t bins_seen() const { return bins_seen_; }
  size_t state_bytes() const;  // everything the stream allocated once, for sizing a target

  // Introspection for tests and tracing: how many plan steps ran on the last Push (in a chain,
  // the first that many), a step's current output and (LIF steps) membrane.
  uint32_t steps_run_last_push() const { return steps_run_; }
  // Whether step `step` ran on the last Push (its operands all arrived, and it emitted).
  bool step_ran(size_t step) const { return is_chain_ ? step < steps_run_ : ran_[step] != 0; }
  const std::vector<float>& step_output(size_t step) const { return states_[step].out; }
  const std::vector<float>& step_membrane(size_t step) const { return states_[step].membrane; }

 private:
  friend class Executor;
  struct StepState {
    std::vector<float> out;
    std::vector<uint32_t> active;  // indices of nonzero outputs, kept for binary outputs
    uint32_t active_count = 0;
    std::vector<float> membrane;  // LIF
    std::vector<float> window;    // temporal pooling ring buffer, [window][in_width]
    uint64_t raw_steps = 0;
    std::vector<float> pooled;    // fused pooling's current pooled input
    std::vector<uint32_t> pooled_active;
    std::vector<float> scratch;   // graph-conv workspace
    std::vector<int32_t> int_sums;  // int8 linear: exact sums before scaling
    std::vector<double> rate_sums;  // spike rate: exact sums of 0/1 and real values
    uint64_t rate_steps = 0;
    std::vector<uint32_t> operand_widths;  // concat: each operand's width
  };
  explicit Stream(std::shared_ptr<const plan::Plan> plan);
  // Runs step `index` on this bin's input `x`; for a binary input, `active` lists its nonzeros.
  // Returns false when the step emits nothing this bin (a pooling window still filling).
  bool RunStep(size_t index, const float* x, const uint32_t* active, uint32_t active_count);
  const float* ValueNow(uint32_t value) const;  // value `value` in this bin (0: the input bin)

  std::shared_ptr<const plan::Plan> plan_;
  std::vector<StepState> states_;
  std::vector<uint32_t> input_active_;
  bool gather_input_ = false;  // list the input's events for the steps reading it
  bool is_chain_ = false;      // every step reads the value just before it
  std::vector<uint8_t> ran_;   // by step: ran on the last Push (plans that are not chains)
  std::vector<const float*> operand_ptrs_;  // concat's operands, sized once
  const float* bin_ = nullptr;  // the bin being pushed
  size_t rate_step_ = 0;       // the spike-rate step, whose sums the scores come from
  std::vector<float> scores_;
  bool scores_fresh_ = false;
  uint64_t bins_seen_ = 0;
  uint32_t steps_run_ = 0;
};

// Runs a static plan (one frame per sample) on blocks of up to `capacity` samples. Created once
// with every buffer it needs (the plan's planned buffers times the capacity, plus scratch);
// Run never allocates, so a control loop can call it every frame.
class StaticSession {
 public:
  // inputs[k]: plan input k for `batch` samples, [sample][width] contiguous (read in place).
  Status Run(const float* const* inputs, size_t num_inputs, uint32_t batch, float* scores);
  // Run without its checks, for inputs already known to fit.
  void RunUnchecked(const float* const* inputs, uint32_t batch, float* scores);
  uint32_t capacity() const { return capacity_; }
  size_t state_bytes() const { return arena_.size() * sizeof(float); }
  // Value v of the last Run, [sample][width]: an input, or a step's result. Sessions made with
  // keep_all_values hold every step's result; otherwise a buffer may since hold a later value.
  const float* value(uint32_t v) const;

 private:
  friend class Executor;
  StaticSession(std::shared_ptr<const plan::Plan> plan, std::shared_ptr<const PackedSteps> packed,
                uint32_t capacity, bool keep_all_values);
  std::shared_ptr<const plan::Plan> plan_;
  std::shared_ptr<const PackedSteps> packed_;
  uint32_t capacity_ = 0;
  std::vector<float> arena_;
  std::vector<float*> step_out_;           // by step: where its result goes
  float* scratch_ = nullptr;
  std::vector<const float*> input_views_;  // the last Run's inputs
  std::vector<const float*> operand_ptrs_;  // concat's operands, sized once
  std::vector<uint32_t> operand_widths_;
};

struct BatchOptions {
  int threads = 1;
  bool trace = false;  // record per-step spike counts and first-step values (BatchResult::trace)
};

// What one plan step did over a batch, when BatchOptions::trace is set.
struct StepTrace {
  std::string name;
  uint32_t width = 0;
  bool is_lif = false;
  std::vector<uint32_t> spike_counts;  // [batch][width], LIF steps
  std::vector<float> first_output;     // [batch][width], the output at the step's first time step
  std::vector<float> first_membrane;   // [batch][width], LIF steps
};

struct BatchResult {
  uint32_t batch = 0;
  uint32_t num_outputs = 0;
  std::vector<float> scores;           // [batch][num_outputs]
  std::vector<uint32_t> predictions;   // [batch]: argmax of the scores
  // Static plans: [batch][num_outputs], score > 0.5 (multi-label sigmoid outputs).
  std::vector<uint8_t> labels;
  std::vector<StepTrace> trace;        // by plan step, when traced
};

// One input array of a static plan: [batch, ...the input's shape] float32, C order.
struct InputView {
  const float* data = nullptr;
  std::vector<int64_t> shape;
};

class Executor {
 public:
  // Checks the plan thoroughly before accepting it.
  static Expected<Executor> Create(plan::Plan plan, const std::string& name_for_errors = "<plan>");
  static Expected<Executor> Load(const std::string& plan_path);

  // The plan as run. For a static plan, each fully connected step's weights live packed in the
  // executor (FullyConnectedOp::weight is then empty), so they are held once, not twice.
  const plan::Plan& plan() const { return *plan_; }
  Stream NewStream() const;

  // input: [batch, taxels, channels, T] float32 in the EvTouch layout (time last); `shape`
  // may also be [taxels, channels, T] for one sample.
  // Whether `shape` is one sample [taxels, channels, T] or a batch [B >= 1, taxels, channels, T]
  // of the plan's input; the error says what was expected and found.
  Status CheckInputShape(const std::vector<int64_t>& shape) const;

  Expected<BatchResult> RunBatch(const float* input, const std::vector<int64_t>& shape,
                                 const BatchOptions& options = {}) const;

  // Static plans. A session for blocks of up to `capacity` samples (1 for a control loop).
  Expected<StaticSession> NewStaticSession(uint32_t capacity, bool keep_all_values = false) const;
  // Whether `inputs` fit the plan's inputs, one array each, with one batch size; returns it.
  // On an error about one input, `failed_input` (when given) receives its index.
  Expected<uint32_t> CheckStaticInputs(const std::vector<InputView>& inputs, size_t* failed_input = nullptr) const;
  // Runs a batch in fixed blocks of kStaticBlock samples, the blocks spread over threads: a
  // sample's result depends on the batch and its place in it, never on the thread count.
  static constexpr uint32_t kStaticBlock = 16;
  Expected<BatchResult> RunStatic(const std::vector<InputView>& inputs, const BatchOptions& options = {}) const;

 private:
  explicit Executor(std::shared_ptr<const plan::Plan> plan, std::shared_ptr<const PackedSteps> packed = nullptr)
      : plan_(std::move(plan)), packed_(std::move(packed)) {}
  std::shared_ptr<const plan::Plan> plan_;
  std::shared_ptr<const PackedSteps> packed_;
};

}  // namespace taxel::executor
