// Plan files: exact round trip of every op kind, refusal of damaged files (never a crash), and
// atomic writes.
#include "plan/plan_io.h"

#include <gtest/gtest.h>
#include <stdlib.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>
#include <string>
#include <vector>

#include "support/tensor_io.h"
#include "tests/plan/plan_fixtures.h"
#include "tests/temp_dir.h"

namespace taxel::plan {
namespace {

// ---------------------------------------------------------------------------------------------
// Round trip.

TEST(PlanFile, SmallPlanHoldsEveryOpKind) {
  std::set<size_t> kinds;
  for (const Step& step : SmallPlan().steps) kinds.insert(step.op.index());
  for (const Step& step : SmallStaticPlan().steps) kinds.insert(step.op.index());
  EXPECT_EQ(kinds.size(), std::variant_size_v<Op>);
  const Status checked = CheckPlan(SmallPlan(), kName);
  EXPECT_TRUE(checked.ok()) << checked.message();
  const Status checked_static = CheckPlan(SmallStaticPlan(), kName);
  EXPECT_TRUE(checked_static.ok()) << checked_static.message();
}

TEST(PlanFile, RoundTripIsExact) {
  const Plan original = SmallPlan();
  const std::string bytes = SerializePlan(original);
  auto read = DeserializePlan(bytes, kName);
  ASSERT_TRUE(read.ok()) << read.status().message();
  ExpectSamePlan(original, *read);
  EXPECT_EQ(SerializePlan(*read), bytes);
  const Status checked = CheckPlan(*read, kName);
  EXPECT_TRUE(checked.ok()) << checked.message();
}

// The small plan's linear step (3 -> 4) in int8, or its static fully connected step in bf16.
TEST(PlanFile, LowPrecisionWeightsRoundTripExactly) {
  Plan original = SmallPlan();
  MakeLinearInt8(original);
  ASSERT_TRUE(CheckPlan(original, kName).ok()) << CheckPlan(original, kName).message();
  const std::string bytes = SerializePlan(original);
  auto read = DeserializePlan(bytes, kName);
  ASSERT_TRUE(read.ok()) << read.status().message();
  ExpectSamePlan(original, *read);
  EXPECT_EQ(SerializePlan(*read), bytes);
}

TEST(PlanFileRejects, BadWeightPrecision) {
  Plan plan = SmallPlan();
  std::get<LinearOp>(plan.steps[6].op).precision = static_cast<WeightPrecision>(3);
  ExpectMessageHas(DeserializeError(SerializePlan(plan)),
                   {"expected a weight precision 0..2 (f32, bf16, int8), found 3"});
}

TEST(PlanFile, StartsWithMagicAndLittleEndianVersion) {
  const std::string bytes = SerializePlan(SmallPlan());
  ASSERT_GE(bytes.size(), 12u);
  EXPECT_EQ(bytes.substr(0, 8), "TAXELPLN");
  EXPECT_EQ(bytes.substr(8, 4), std::string("\x05\x00\x00\x00", 4));
}

TEST(PlanFile, EmptyStringsAndVectorsRoundTrip) {
  const Plan original = OneStepPlan(GraphConvOp{});
  auto read = DeserializePlan(SerializePlan(original), kName);
  ASSERT_TRUE(read.ok()) << read.status().message();
  ExpectSamePlan(original, *read);
}

// ---------------------------------------------------------------------------------------------
// Damaged files.

TEST(PlanFileRejects, BadMagic) {
  std::string flipped = SerializePlan(SmallPlan());
  flipped[3] = 'Q';
  for (const std::string& bytes : {std::string(), std::string("TAXEL"), flipped,
                                   std::string("\x93NUMPY\x01\x00", 8)}) {
    ExpectMessageHas(DeserializeError(bytes), {"not a taxel plan (expected the magic bytes TAXELPLN)"});
  }
}

TEST(PlanFileRejects, OtherVersionNamesBoth) {
  Plan newer = SmallPlan();
  newer.version = 6;
  ExpectMessageHas(DeserializeError(SerializePlan(newer)),
                   {"plan version 6, this executor reads version 5"});
  std::string zero = SerializePlan(SmallPlan());
  PutU32(zero, 8, 0);
  ExpectMessageHas(DeserializeError(zero), {"plan version 0, this executor reads version 5"});
  Plan older = SmallPlan();
  older.version = 1;  // the chain format before steps named their operands
  ExpectMessageHas(DeserializeError(SerializePlan(older)),
                   {"plan version 1, this executor reads version 5", "compile the model again"});
  Plan chain_only = SmallPlan();
  chain_only.version = 3;  // spiking plans were chains: plans written before then are compiled again
  ExpectMessageHas(DeserializeError(SerializePlan(chain_only)),
                   {"plan version 3, this executor reads version 5", "compile the model again"});
  Plan f32_only = SmallPlan();
  f32_only.version = 4;  // weights were f32 only: the linear records lack their precision
  ExpectMessageHas(DeserializeError(SerializePlan(f32_only)),
                   {"plan version 4, this executor reads version 5", "compile the model again"});
}

TEST(PlanFileRejects, EveryPrefixIsAnError) {
  const std::string bytes = SerializePlan(SmallPlan());
  for (size_t n = 0; n < bytes.size(); ++n) {
    const std::string message = DeserializeError(bytes.substr(0, n));
    ASSERT_FALSE(message.empty()) << "prefix of " << n << " bytes";
    ExpectMessageHas(message, {n < 8 ? "not a taxel plan" : "truncated plan"});
  }
}

// Offsets are file offsets: magic (8), version (4), then the model name's length (4) and bytes.
TEST(PlanFileRejects, TruncationNamesTheFileOffset) {
  Plan plan = SmallPlan();
  plan.model_name = "m";
  const std::string bytes = SerializePlan(plan);
  ExpectMessageHas(DeserializeError(bytes.substr(0, 10)),
                   {kName + ": at byte 8: truncated plan: version needs 4 bytes, 2 remain"});
  ExpectMessageHas(DeserializeError(bytes.substr(0, 14)),
                   {kName + ": at byte 12: truncated plan: model name needs 4 bytes, 2 remain"});
  ExpectMessageHas(DeserializeError(bytes.substr(0, 16)),
                   {kName + ": at byte 16: truncated plan: model name needs 1 bytes, 0 remain"});
}

TEST(PlanFileRejects, TrailingBytes) {
  const std::string bytes = SerializePlan(SmallPlan());
  for (const std::string& extra : {std::string(1, '\0'), std::string(4, '\0'), std::string("x")}) {
    ExpectMessageHas(DeserializeError(bytes + extra), {"unexpected bytes after the buffer sizes"});
  }
}

TEST(PlanFileRejects, UnknownOpTag) {
  // A lone spike_rate step's 4-byte op tag is followed by the output value and an empty
  // buffer-size vector (4 bytes each).
  const std::string bytes = SerializePlan(OneStepPlan(SpikeRateOp{}));
  ASSERT_TRUE(DeserializePlan(bytes, kName).ok());
  for (uint32_t tag : {0u, 13u, 0xffffffffu}) {
    std::string damaged = bytes;
    PutU32(damaged, damaged.size() - 12, tag);
    ExpectMessageHas(DeserializeError(damaged), {"expected an op tag 1..12, found " + std::to_string(tag)});
  }
}

TEST(PlanFileRejects, BadConvStrategy) {
  for (uint32_t strategy : {0u, 4u}) {
    Plan plan = SmallPlan();
    std::get<GraphConvOp>(plan.steps[1].op).strategy = static_cast<ConvStrategy>(strategy);
    ExpectMessageHas(DeserializeError(SerializePlan(plan)),
                     {"expected a conv strategy 1..3, found " + std::to_string(strategy)});
  }
}

TEST(PlanFileRejects, BadLifReset) {
  for (uint32_t reset : {0u, 3u}) {
    Plan plan = SmallPlan();
    std::get<LifOp>(plan.steps[3].op).reset = static_cast<LifReset>(reset);
    ExpectMessageHas(DeserializeError(SerializePlan(plan)),
                     {"expected a LIF reset 1..2, found " + std::to_string(reset)});
  }
}

TEST(PlanFileRejects, AbsurdStepCount) {
  // Empty names: magic 8, version 4, two empty strings 8, static flag 4, input count 4, one
  // input (empty name 4, five fields 20, data-field count 4) -> step count at 56.
  std::string bytes = SerializePlan(OneStepPlan(SpikeRateOp{}));
  PutU32(bytes, 56, 5000);
  ExpectMessageHas(DeserializeError(bytes), {"expected at most 4096 steps, found 5000"});
}

TEST(PlanFileRejects, AbsurdInputFieldCount) {
  std::string bytes = SerializePlan(OneStepPlan(SpikeRateOp{}));
  PutU32(bytes, 52, 5000);
  ExpectMessageHas(DeserializeError(bytes), {"input '': expected at most 16 fields, found 5000"});
}

TEST(PlanFile, InputDataFieldsRoundTrip) {
  Plan plan = SmallPlan();
  plan.inputs[0].fields = {"tactile", "positions"};
  auto read = DeserializePlan(SerializePlan(plan), "fields.taxelplan");
  ASSERT_TRUE(read.ok()) << read.status().message();
  EXPECT_EQ(read->inputs[0].fields, (std::vector<std::string>{"tactile", "positions"}));
}

TEST(PlanFileRejects, AbsurdLengthsAreTruncationNotAllocation) {
  std::string name = SerializePlan(OneStepPlan(SpikeRateOp{}));
  PutU32(name, 12, 0xffffffffu);
  ExpectMessageHas(DeserializeError(name), {"at byte 16: truncated plan: model name needs 4294967295 bytes"});

  // A linear step with no weights ends with the bias vector's element count, then its precision
  // and three empty low-precision vectors (16 bytes), then the output value and the empty
  // buffer-size vector.
  std::string bias = SerializePlan(OneStepPlan(LinearOp{}));
  PutU32(bias, bias.size() - 28, 0xffffffffu);
  ExpectMessageHas(DeserializeError(bias), {"truncated plan: bias needs 17179869180 bytes, 24 remain"});
}

// ---------------------------------------------------------------------------------------------
// Plan files on disk.

using testing::TempDir;

TEST(PlanFileOnDisk, WriteThenRead) {
  TempDir dir;
  const Status written = WritePlanFile(SmallPlan(), dir.file("tiny.taxelplan"));
  ASSERT_TRUE(written.ok()) << written.message();
  EXPECT_EQ(dir.entries(), (std::vector<std::string>{"tiny.taxelplan"}));  // no temporary left
  auto read = ReadPlanFile(dir.file("tiny.taxelplan"));
  ASSERT_TRUE(read.ok()) << read.status().message();
  ExpectSamePlan(SmallPlan(), *read);
}

TEST(PlanFileOnDisk, LargeVectorsAreWrittenAsTheBytesSerializePlanGives) {
  // The file is written in pieces (views of vectors of 4 KiB and more, small fields in between):
  // its bytes must be SerializePlan's, for weights of every element size.
  Plan plan = SmallPlan();
  auto& l = std::get<LinearOp>(plan.steps[6].op);
  l.precision = WeightPrecision::kBf16;
  l.weight_by_input.clear();
  l.low.bf16.assign(12, 0x3f80);
  plan.steps[6].name = std::string(5000, 'n');  // a long string field between the views
  auto& conv = std::get<GraphConvOp>(plan.steps[1].op);
  conv.hop_weights.resize(4000, 0.5f);  // mismatched sizes are the checker's business, not the writer's
  TempDir dir;
  ASSERT_TRUE(WritePlanFile(plan, dir.file("big.taxelplan")).ok());
  std::ifstream in(dir.file("big.taxelplan"), std::ios::binary);
  const std::string on_disk((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(on_disk, SerializePlan(plan));
}

TEST(PlanFileOnDisk, OverwriteReplacesTheWholeFile) {
  TempDir dir;
  ASSERT_TRUE(WritePlanFile(SmallPlan(), dir.file("p")).ok());
  const Plan smaller = OneStepPlan(SpikeRateOp{});
  ASSERT_TRUE(WritePlanFile(smaller, dir.file("p")).ok());
  auto read = ReadPlanFile(dir.file("p"));
  ASSERT_TRUE(read.ok()) << read.status().message();
  ExpectSamePlan(smaller, *read);
  EXPECT_EQ(dir.entries(), (std::vector<std::string>{"p"}));
}

TEST(PlanFileOnDisk, MissingDirectoryFailsWithoutCreatingFiles) {
  TempDir dir;
  const Status status = WritePlanFile(SmallPlan(), dir.file("missing/tiny.taxelplan"));
  ASSERT_FALSE(status.ok());
  ExpectMessageHas(status.message(), {dir.file("missing/tiny.taxelplan")});
  EXPECT_TRUE(dir.entries().empty());
}

TEST(PlanFileOnDisk, FailedRenameLeavesNoTemporary) {
  TempDir dir;
  std::filesystem::create_directory(dir.path() / "p");  // a directory where the file should go
  ASSERT_FALSE(WritePlanFile(SmallPlan(), dir.file("p")).ok());
  EXPECT_EQ(dir.entries(), (std::vector<std::string>{"p"}));
  EXPECT_TRUE(std::filesystem::is_empty(dir.path() / "p"));
}

TEST(PlanFileOnDisk, ReadErrorsNameThePath) {
  TempDir dir;
  auto missing = ReadPlanFile(dir.file("absent"));
  ASSERT_FALSE(missing.ok());
  ExpectMessageHas(missing.status().message(), {dir.file("absent")});

  ASSERT_TRUE(WriteFileAtomically(dir.file("cut"), SerializePlan(SmallPlan()).substr(0, 30)).ok());
  auto cut = ReadPlanFile(dir.file("cut"));
  ASSERT_FALSE(cut.ok());
  ExpectMessageHas(cut.status().message(), {dir.file("cut") + ": at byte ", "truncated plan"});
}

// ---------------------------------------------------------------------------------------------
// Static plans.

TEST(StaticPlanFile, RoundTripIsExact) {
  const std::string bytes = SerializePlan(SmallStaticPlan());
  auto read = DeserializePlan(bytes, kName);
  ASSERT_TRUE(read.ok()) << read.status().message();
  EXPECT_TRUE(read->is_static);
  EXPECT_EQ(read->inputs.size(), 2u);
  EXPECT_EQ(read->inputs[1].features, 2u);
  EXPECT_EQ(read->buffer_floats, (std::vector<uint32_t>{4, 4}));
  EXPECT_EQ(read->steps[3].operands, (std::vector<uint32_t>{4, 1}));
  EXPECT_EQ(SerializePlan(*read), bytes);
  const Status checked = CheckPlan(*read, kName);
  EXPECT_TRUE(checked.ok()) << checked.message();
}

TEST(StaticPlanFile, BadEnumsAreRejected) {
  Plan form = SmallStaticPlan();
  std::get<StaticGraphConvOp>(form.steps[0].op).form = static_cast<PropagationForm>(7);
  ExpectMessageHas(DeserializeError(SerializePlan(form)), {"expected a propagation form 1..3, found 7"});
  Plan act = SmallStaticPlan();
  std::get<ActivationOp>(act.steps[1].op).activation = static_cast<Activation>(5);
  ExpectMessageHas(DeserializeError(SerializePlan(act)), {"expected an activation 0..2, found 5"});
}

}  // namespace
}  // namespace taxel::plan
