// .safetensors files: hand-built bytes, layout, round trips from memory and from a file, every
// rejection.
#include "support/tensor_io.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <stdlib.h>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "tests/support/tensor_io_fixtures.h"
#include "tests/test_paths.h"

namespace taxel {
namespace {

// ---------------------------------------------------------------------------------------------
// .safetensors: known bytes

// Tensors deliberately out of name order in the header and data, with metadata and several
// dtypes: b F32 [2] @[0,8), a F64 [1] @[8,16), h F16 [2] @[16,20), i I64 [] @[20,28).
std::string HandBuiltSafetensors() {
  const std::string header = R"({"__metadata__":{"format":"pt"},)"
                             R"("b":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},)"
                             R"("a":{"dtype":"F64","shape":[1],"data_offsets":[8,16]},)"
                             R"("h":{"dtype":"F16","shape":[2],"data_offsets":[16,20]},)"
                             R"("i":{"dtype":"I64","shape":[],"data_offsets":[20,28]}})";
  const std::string data = std::string("\x00\x00\x80\x3f\x00\x00\x20\xc1", 8) +  // 1, -10
                           DoubleBytes({0.125}) +
                           std::string("\x00\x3c\x01\x80", 4) +  // F16 1.0, -2^-24
                           LittleEndian(9, 8);
  return Safetensors(header, data);
}

TEST(SafetensorsTest, ParsesHandBuiltFileWithKnownOffsets) {
  Expected<SafetensorsFile> file = SafetensorsFile::Parse(HandBuiltSafetensors(), "hand.st");
  ASSERT_TRUE(file.ok()) << file.status().message();
  EXPECT_EQ(file->path(), "hand.st");
  EXPECT_EQ(file->names(), (std::vector<std::string>{"a", "b", "h", "i"}));
  EXPECT_TRUE(file->contains("b"));
  EXPECT_FALSE(file->contains("__metadata__"));

  Expected<FloatTensor> b = file->Get("b");
  ASSERT_TRUE(b.ok()) << b.status().message();
  EXPECT_EQ(b->shape, std::vector<int64_t>{2});
  EXPECT_EQ(b->data, (std::vector<float>{1, -10}));

  Expected<FloatTensor> a = file->Get("a");
  ASSERT_TRUE(a.ok()) << a.status().message();
  EXPECT_EQ(a->data, std::vector<float>{0.125f});

  Expected<FloatTensor> h = file->Get("h");
  ASSERT_TRUE(h.ok()) << h.status().message();
  EXPECT_EQ(h->data, (std::vector<float>{1.0f, -5.9604644775390625e-8f}));
}

TEST(SafetensorsTest, GetRefusesNonFloatDtypeButListsIt) {
  Expected<SafetensorsFile> file = SafetensorsFile::Parse(HandBuiltSafetensors(), "hand.st");
  ASSERT_TRUE(file.ok()) << file.status().message();
  EXPECT_TRUE(file->contains("i"));
  ExpectError(file->Get("i"), {"hand.st", "'i'", "I64"});
}

TEST_F(TempDirTest, WriteSafetensorsProducesSortedContiguousAlignedLayout) {
  const std::map<std::string, FloatTensor> tensors = {
      {"zeta", {{3}, {1, 2, 3}}},
      {"alpha", {{1, 2}, {4, 5}}},
      {"scalar", {{}, {6}}},
      {"empty", {{0, 4}, {}}},
  };
  ASSERT_TRUE(WriteSafetensors(PathFor("w.safetensors"), tensors).ok());
  EXPECT_EQ(DirectoryEntries(), std::vector<std::string>{"w.safetensors"});
  const std::string bytes = *ReadFileToString(PathFor("w.safetensors"));

  uint64_t header_length = 0;
  for (int i = 7; i >= 0; --i)
    header_length = (header_length << 8) | static_cast<unsigned char>(bytes[i]);
  EXPECT_EQ(header_length % 8, 0u);
  const std::string header_text = bytes.substr(8, header_length);
  const nlohmann::json header = nlohmann::json::parse(header_text, nullptr, false);
  ASSERT_FALSE(header.is_discarded()) << header_text;

  // Sorted by name, each tensor starting where the previous one ended.
  EXPECT_LT(header_text.find("\"alpha\""), header_text.find("\"empty\""));
  EXPECT_LT(header_text.find("\"scalar\""), header_text.find("\"zeta\""));
  EXPECT_EQ(header["alpha"]["data_offsets"], nlohmann::json::array({0, 8}));
  EXPECT_EQ(header["empty"]["data_offsets"], nlohmann::json::array({8, 8}));
  EXPECT_EQ(header["scalar"]["data_offsets"], nlohmann::json::array({8, 12}));
  EXPECT_EQ(header["zeta"]["data_offsets"], nlohmann::json::array({12, 24}));
  EXPECT_EQ(header["alpha"]["dtype"], "F32");
  EXPECT_EQ(header["scalar"]["shape"], nlohmann::json::array());
  EXPECT_EQ(bytes.size(), 8 + header_length + 24);
  EXPECT_EQ(bytes.substr(8 + header_length), FloatBytes({4, 5, 6, 1, 2, 3}));
}

TEST_F(TempDirTest, SafetensorsRoundTrip) {
  const std::map<std::string, FloatTensor> tensors = {
      {"fc1.weight", {{2, 3}, {1, -2, 3.5f, 0, 1e-7f, -1e7f}}},
      {"fc1.bias", {{2}, {0.25f, -0.75f}}},
      {"step", {{}, {3}}},
      {"nothing", {{0}, {}}},
      {"ünïcode name", {{1}, {9}}},
  };
  ASSERT_TRUE(WriteSafetensors(PathFor("rt.safetensors"), tensors).ok());
  Expected<SafetensorsFile> file = SafetensorsFile::Open(PathFor("rt.safetensors"));
  ASSERT_TRUE(file.ok()) << file.status().message();
  EXPECT_EQ(file->path(), PathFor("rt.safetensors"));
  std::vector<std::string> expected_names;
  for (const auto& entry : tensors) expected_names.push_back(entry.first);
  EXPECT_EQ(file->names(), expected_names);
  for (const auto& [name, tensor] : tensors) {
    SCOPED_TRACE(name);
    Expected<FloatTensor> read = file->Get(name);
    ASSERT_TRUE(read.ok()) << read.status().message();
    EXPECT_EQ(read->shape, tensor.shape);
    EXPECT_EQ(read->data, tensor.data);
  }
}

TEST_F(TempDirTest, SafetensorsFromAFileDecodesAsFromMemory) {
  // BF16 1.0 and -2.0, then F32 0.5: tensors read from the open file, not from a copy of it.
  const std::string bytes = Safetensors(
      R"({"b":{"dtype":"BF16","shape":[2],"data_offsets":[0,4]},"f":{"dtype":"F32","shape":[1],"data_offsets":[4,8]}})",
      std::string("\x80\x3f\x00\xc0", 4) + std::string("\x00\x00\x00\x3f", 4));
  ASSERT_TRUE(WriteFileAtomically(PathFor("mixed.safetensors"), bytes).ok());
  auto file = SafetensorsFile::Open(PathFor("mixed.safetensors"));
  ASSERT_TRUE(file.ok()) << file.status().message();
  auto b = file->Get("b");
  ASSERT_TRUE(b.ok()) << b.status().message();
  EXPECT_EQ(b->data, (std::vector<float>{1.f, -2.f}));
  auto f = file->Get("f");
  ASSERT_TRUE(f.ok()) << f.status().message();
  EXPECT_EQ(f->data, (std::vector<float>{0.5f}));
}

TEST_F(TempDirTest, SafetensorsFileThatShrinksAfterOpeningIsAnError) {
  ASSERT_TRUE(WriteSafetensors(PathFor("shrinks.safetensors"), {{"t", {{4}, {1, 2, 3, 4}}}}).ok());
  auto file = SafetensorsFile::Open(PathFor("shrinks.safetensors"));
  ASSERT_TRUE(file.ok()) << file.status().message();
  std::filesystem::resize_file(PathFor("shrinks.safetensors"), 20);  // into the header
  ExpectError(file->Get("t"), {PathFor("shrinks.safetensors"), "tensor 't': read failed at byte",
                               "changed since it was opened"});
}

TEST_F(TempDirTest, SafetensorsFileRejectionsEqualTheInMemoryOnes) {
  const std::string bytes = Safetensors(
      R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[0,4]},"b":{"dtype":"F32","shape":[1],"data_offsets":[2,6]}})",
      std::string(8, '\0'));
  ASSERT_TRUE(WriteFileAtomically(PathFor("overlap.safetensors"), bytes).ok());
  auto from_file = SafetensorsFile::Open(PathFor("overlap.safetensors"));
  auto from_memory = SafetensorsFile::Parse(bytes, PathFor("overlap.safetensors"));
  ASSERT_FALSE(from_file.ok());
  ASSERT_FALSE(from_memory.ok());
  EXPECT_EQ(from_file.status().message(), from_memory.status().message());
  EXPECT_NE(from_file.status().message().find("overlap the previous tensor 'a'"), std::string::npos);
}

TEST_F(TempDirTest, WriteSafetensorsWithNoTensors) {
  ASSERT_TRUE(WriteSafetensors(PathFor("none.safetensors"), {}).ok());
  Expected<SafetensorsFile> file = SafetensorsFile::Open(PathFor("none.safetensors"));
  ASSERT_TRUE(file.ok()) << file.status().message();
  EXPECT_TRUE(file->names().empty());
}

// ---------------------------------------------------------------------------------------------
// .safetensors: rejections

const char kOneTensorHeader[] = R"({"t":{"dtype":"F32","shape":[2,3],"data_offsets":[0,24]}})";

TEST(SafetensorsRejectTest, ShorterThanLengthField) {
  ExpectError(SafetensorsFile::Parse("abc", "short.st"), {"short.st", "truncated", "3 bytes"});
}

TEST(SafetensorsRejectTest, HeaderLengthLargerThanFile) {
  const std::string bytes = LittleEndian(1000, 8) + "{}";
  ExpectError(SafetensorsFile::Parse(bytes, "len.st"),
              {"len.st", "header length 1000", "larger than the 2 bytes"});
}

TEST(SafetensorsRejectTest, HeaderLengthAbove100MB) {
  const std::string bytes = LittleEndian(uint64_t{1} << 62, 8) + "{}";
  ExpectError(SafetensorsFile::Parse(bytes, "huge.st"),
              {"huge.st", std::to_string(uint64_t{1} << 62), "100 MB"});
}

TEST(SafetensorsRejectTest, InvalidJson) {
  ExpectError(SafetensorsFile::Parse(Safetensors(R"({"t": {"dtype": )", ""), "json.st"),
              {"json.st", "not valid JSON"});
  ExpectError(SafetensorsFile::Parse(Safetensors("[1, 2]", ""), "array.st"),
              {"array.st", "not a JSON object"});
}

TEST(SafetensorsRejectTest, UnknownDtype) {
  ExpectError(SafetensorsFile::Parse(
                  Safetensors(R"({"t":{"dtype":"F128","shape":[1],"data_offsets":[0,16]}})",
                              std::string(16, '\0')),
                  "dtype.st"),
              {"dtype.st", "tensor 't'", "unknown dtype 'F128'"});
}

TEST(SafetensorsRejectTest, OffsetsOutOfRange) {
  ExpectError(
      SafetensorsFile::Parse(Safetensors(kOneTensorHeader, std::string(20, '\0')), "oor.st"),
      {"oor.st", "tensor 't'", "[0, 24] are out of range of the 20-byte data section"});
  ExpectError(SafetensorsFile::Parse(
                  Safetensors(R"({"t":{"dtype":"F32","shape":[0],"data_offsets":[8,4]}})",
                              std::string(8, '\0')),
                  "reversed.st"),
              {"reversed.st", "[8, 4] are out of range"});
}

TEST(SafetensorsRejectTest, SizeMismatchWithShape) {
  ExpectError(SafetensorsFile::Parse(
                  Safetensors(R"({"t":{"dtype":"F32","shape":[2,3],"data_offsets":[0,20]}})",
                              std::string(24, '\0')),
                  "size.st"),
              {"size.st", "tensor 't'", "2*3*4 = 24 bytes", "[0, 20] hold 20"});
}

TEST(SafetensorsRejectTest, AbsurdShapeIsRejectedBeforeAllocating) {
  ExpectError(
      SafetensorsFile::Parse(
          Safetensors(R"({"t":{"dtype":"F32","shape":[1099511627776],"data_offsets":[0,4]}})",
                      std::string(4, '\0')),
          "big.st"),
      {"big.st", "more than 2147483648 elements"});
  ExpectError(
      SafetensorsFile::Parse(
          Safetensors(
              R"({"t":{"dtype":"F32","shape":[18446744073709551615],"data_offsets":[0,4]}})",
              std::string(4, '\0')),
          "u64.st"),
      {"u64.st", "does not fit in 64 bits"});
}

TEST(SafetensorsRejectTest, MalformedEntries) {
  struct Case {
    std::string header;
    std::string expected;
  };
  const std::vector<Case> cases = {
      {R"({"t":5})", "entry is not a JSON object"},
      {R"({"t":{"shape":[1],"data_offsets":[0,4]}})", "'dtype' is missing"},
      {R"({"t":{"dtype":7,"shape":[1],"data_offsets":[0,4]}})",
       "'dtype' is missing or not a string"},
      {R"({"t":{"dtype":"F32","data_offsets":[0,4]}})", "'shape' is missing"},
      {R"({"t":{"dtype":"F32","shape":"1","data_offsets":[0,4]}})",
       "'shape' is missing or not an array"},
      {R"({"t":{"dtype":"F32","shape":[-1],"data_offsets":[0,4]}})",
       "shape dimension must be a non-negative integer, found -1"},
      {R"({"t":{"dtype":"F32","shape":[1.5],"data_offsets":[0,4]}})", "found 1.5"},
      {R"({"t":{"dtype":"F32","shape":[1]}})", "'data_offsets' is missing"},
      {R"({"t":{"dtype":"F32","shape":[1],"data_offsets":[0,4,8]}})", "[begin, end] pair"},
      {R"({"t":{"dtype":"F32","shape":[1],"data_offsets":[0,"4"]}})", "data_offsets end must be"},
      {R"({"t":{"dtype":"F32","shape":[1],"data_offsets":[-4,4]}})", "data_offsets begin must be"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.header);
    ExpectError(SafetensorsFile::Parse(Safetensors(c.header, std::string(8, '\0')), "bad.st"),
                {"bad.st: tensor 't'", c.expected});
  }
}

// A header whose shape is an array nested 100,000 deep (200 KB) once overflowed the stack when
// the error path printed it.
TEST(SafetensorsRejectTest, DeeplyNestedJsonIsRefusedWithoutRecursion) {
  const std::string nested = std::string(100000, '[') + std::string(100000, ']');
  ExpectError(SafetensorsFile::Parse(
                  Safetensors(R"({"t":{"dtype":"F32","shape":)" + nested + R"(,"data_offsets":[0,4]}})",
                              std::string(4, '\0')),
                  "deep.st"),
              {"deep.st: header: JSON nested deeper than 3 levels at byte 29"});
  ExpectError(SafetensorsFile::Parse(
                  Safetensors(R"({"t":{"dtype":"F32","shape":[1],"data_offsets":[[0],4]}})", std::string(4, '\0')),
                  "offsets.st"),
              {"offsets.st", "nested deeper than 3 levels"});
  // One level less is a type error that names the value by its size, never by printing it.
  ExpectError(SafetensorsFile::Parse(
                  Safetensors(R"({"t":{"dtype":"F32","shape":["12"],"data_offsets":[0,4]}})", std::string(4, '\0')),
                  "typed.st"),
              {"typed.st: tensor 't'", "shape dimension must be a non-negative integer, found the string \"12\""});
}

// The format forbids each of these: a key twice, data that the tensors do not tile exactly, and
// bytes other than spaces around the JSON.
TEST(SafetensorsRejectTest, StrictLayout) {
  const std::string two = R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[0,4]},)";
  ExpectError(SafetensorsFile::Parse(Safetensors(two + R"("a":{"dtype":"F32","shape":[1],"data_offsets":[4,8]}})",
                                                 std::string(8, '\0')),
                                     "dup.st"),
              {"dup.st: header: JSON has the key \"a\" twice in one object"});
  ExpectError(SafetensorsFile::Parse(
                  Safetensors(R"({"t":{"dtype":"F32","dtype":"F64","shape":[1],"data_offsets":[0,4]}})",
                              std::string(4, '\0')),
                  "dupfield.st"),
              {"dupfield.st", "the key \"dtype\" twice"});
  ExpectError(SafetensorsFile::Parse(Safetensors(two + R"("b":{"dtype":"F32","shape":[1],"data_offsets":[2,6]}})",
                                                 std::string(8, '\0')),
                                     "overlap.st"),
              {"overlap.st: tensor 'b': data_offsets [2, 6] overlap the previous tensor 'a'"});
  ExpectError(SafetensorsFile::Parse(Safetensors(two + R"("b":{"dtype":"F32","shape":[1],"data_offsets":[8,12]}})",
                                                 std::string(12, '\0')),
                                     "gap.st"),
              {"gap.st: tensor 'b': data_offsets [8, 12] leave a gap after byte 4"});
  ExpectError(SafetensorsFile::Parse(Safetensors(R"({"t":{"dtype":"F32","shape":[1],"data_offsets":[0,4]}})",
                                                 std::string(6, '\0')),
                                     "trailing.st"),
              {"trailing.st: the data section has 6 bytes, the tensors use 4 (2 trailing bytes)"});
  ExpectError(SafetensorsFile::Parse(Safetensors(R"({"t":{"dtype":"F32","shape":[1],"data_offsets":[0,4]}})" +
                                                     std::string(3, '\0'),
                                                 std::string(4, '\0')),
                                     "nul.st"),
              {"nul.st: header: JSON has a NUL byte at byte 54"});
  ExpectError(SafetensorsFile::Parse(Safetensors(R"({"__metadata__":{"k":5}})", ""), "meta.st"),
              {"meta.st: '__metadata__' value of 'k' must be a string, found 5"});
  // Space padding is the format's own.
  Expected<SafetensorsFile> padded = SafetensorsFile::Parse(
      Safetensors(R"({"t":{"dtype":"F32","shape":[1],"data_offsets":[0,4]}}   )", FloatBytes({2.5f})), "pad.st");
  ASSERT_TRUE(padded.ok()) << padded.status().message();
  EXPECT_EQ(padded->Get("t")->data, std::vector<float>{2.5f});
}

TEST(SafetensorsRejectTest, GetUnknownTensorName) {
  Expected<SafetensorsFile> file = SafetensorsFile::Parse(HandBuiltSafetensors(), "names.st");
  ASSERT_TRUE(file.ok()) << file.status().message();
  ExpectError(file->Get("nope"), {"names.st", "no tensor named 'nope'", "has 4: a, b, h, i"});
  ExpectError(file->Get("__metadata__"), {"no tensor named '__metadata__'"});
}

TEST_F(TempDirTest, SafetensorsOpenMissingFile) {
  const std::string path = PathFor("absent.safetensors");
  ExpectError(SafetensorsFile::Open(path), {path, "No such file or directory"});
}

TEST_F(TempDirTest, WriteSafetensorsRejectsBadInput) {
  const std::string path = PathFor("bad.safetensors");
  ExpectError(WriteSafetensors(path, {{"w", {{4}, {1, 2}}}}),
              {path, "tensor 'w'", "[4] has 4 elements but data has 2"});
  ExpectError(WriteSafetensors(path, {{"__metadata__", {{}, {1}}}}), {path, "reserved"});
  ExpectError(WriteSafetensors(path, {{"bad\xff", {{}, {1}}}}), {path, "not valid UTF-8"});
  EXPECT_TRUE(DirectoryEntries().empty());
}

TEST_F(TempDirTest, WritersFailForMissingDirectory) {
  const std::string npy = PathFor("missing/a.npy");
  const std::string st = PathFor("missing/a.safetensors");
  ExpectError(WriteNpy(npy, FloatTensor{{1}, {1}}), {npy});
  ExpectError(WriteSafetensors(st, {{"x", {{1}, {1}}}}), {st});
  EXPECT_FALSE(fs::exists(PathFor("missing")));
}

// ---------------------------------------------------------------------------------------------
// Golden reference files written by the PyTorch reference implementation.

TEST(GoldenFilesTest, ReadsSgnetInputAndWeights) {
  const std::string dir = testing::GoldenDir("sgnet_objects_mst_k3");
  const std::string input_path = dir + "/input.npy";
  const std::string weights_path = dir + "/weights.safetensors";
  if (!fs::exists(input_path) || !fs::exists(weights_path)) {
    GTEST_SKIP() << "golden files not found in " << dir
                 << " (set TAXEL_SHARED_DIR to the shared folder to run this test)";
  }

  Expected<FloatTensor> input = ReadNpy(input_path);
  ASSERT_TRUE(input.ok()) << input.status().message();
  EXPECT_EQ(input->shape, (std::vector<int64_t>{4, 39, 2, 250}));
  EXPECT_EQ(input->data.size(), 4u * 39 * 2 * 250);
  for (float v : input->data)
    ASSERT_TRUE(v == 0.0f || v == 1.0f) << "EvTouch spikes are 0/1, got " << v;

  Expected<SafetensorsFile> weights = SafetensorsFile::Open(weights_path);
  ASSERT_TRUE(weights.ok()) << weights.status().message();
  EXPECT_FALSE(weights->contains("__metadata__"));
  Expected<FloatTensor> fc1 = weights->Get("fc1.weight");
  ASSERT_TRUE(fc1.ok()) << fc1.status().message();
  EXPECT_EQ(fc1->shape, (std::vector<int64_t>{128, 2496}));
  EXPECT_EQ(fc1->data.size(), 128u * 2496);
}

}  // namespace
}  // namespace taxel
