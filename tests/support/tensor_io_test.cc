#include "tests/test_paths.h"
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

namespace taxel {
namespace {

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------------
// Byte builders for hand-made files.

std::string LittleEndian(uint64_t value, int num_bytes) {
  std::string out;
  for (int i = 0; i < num_bytes; ++i) out.push_back(static_cast<char>((value >> (8 * i)) & 0xff));
  return out;
}

std::string FloatBytes(const std::vector<float>& values) {
  std::string out;
  for (float v : values) {
    uint32_t bits;
    std::memcpy(&bits, &v, 4);
    out += LittleEndian(bits, 4);
  }
  return out;
}

std::string DoubleBytes(const std::vector<double>& values) {
  std::string out;
  for (double v : values) {
    uint64_t bits;
    std::memcpy(&bits, &v, 8);
    out += LittleEndian(bits, 8);
  }
  return out;
}

// An .npy file with the given version and header text (no padding added).
std::string Npy(int major, const std::string& header, const std::string& data) {
  std::string out = std::string("\x93NUMPY", 6);
  out.push_back(static_cast<char>(major));
  out.push_back('\0');
  out += LittleEndian(header.size(), major == 1 ? 2 : 4);
  return out + header + data;
}

std::string NpyHeader(const std::string& descr, const std::string& shape,
                      const std::string& fortran = "False") {
  return "{'descr': '" + descr + "', 'fortran_order': " + fortran + ", 'shape': " + shape + ", }\n";
}

std::string Safetensors(const std::string& header_json, const std::string& data) {
  return LittleEndian(header_json.size(), 8) + header_json + data;
}

void ExpectMessageContains(const std::string& message, const std::vector<std::string>& parts) {
  for (const std::string& part : parts) {
    EXPECT_NE(message.find(part), std::string::npos) << "'" << part << "' not in: " << message;
  }
}

// Fails the test unless `result` is an error whose message contains every one of `parts`.
template <class T>
void ExpectError(const Expected<T>& result, const std::vector<std::string>& parts) {
  ASSERT_FALSE(result.ok()) << "expected an error containing '" << parts.front() << "'";
  ExpectMessageContains(result.status().message(), parts);
}

void ExpectError(const Status& status, const std::vector<std::string>& parts) {
  ASSERT_FALSE(status.ok()) << "expected an error containing '" << parts.front() << "'";
  ExpectMessageContains(status.message(), parts);
}

class TempDirTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string pattern = ::testing::TempDir() + "/tensor_io_test_XXXXXX";
    ASSERT_NE(::mkdtemp(pattern.data()), nullptr) << "mkdtemp failed for " << pattern;
    dir_ = pattern;
  }
  void TearDown() override {
    std::error_code ignored;
    fs::remove_all(dir_, ignored);
  }

  std::string PathFor(const std::string& name) const { return (dir_ / name).string(); }

  std::vector<std::string> DirectoryEntries() const {
    std::vector<std::string> names;
    for (const auto& entry : fs::directory_iterator(dir_)) {
      names.push_back(entry.path().filename().string());
    }
    std::sort(names.begin(), names.end());
    return names;
  }

  fs::path dir_;
};

// ---------------------------------------------------------------------------------------------
// FloatTensor

TEST(FloatTensorTest, NumElementsIsProductOfShape) {
  EXPECT_EQ(FloatTensor{}.num_elements(), 1);
  EXPECT_EQ((FloatTensor{{7}, {}}).num_elements(), 7);
  EXPECT_EQ((FloatTensor{{2, 3, 4}, {}}).num_elements(), 24);
  EXPECT_EQ((FloatTensor{{5, 0, 3}, {}}).num_elements(), 0);
}

TEST(FloatTensorTest, NumElementsSaturatesInsteadOfOverflowing) {
  const FloatTensor huge{{int64_t{1} << 40, int64_t{1} << 40}, {}};
  EXPECT_EQ(huge.num_elements(), std::numeric_limits<int64_t>::max());
}

// ---------------------------------------------------------------------------------------------
// WriteFileAtomically / ReadFileToString

using FileIoTest = TempDirTest;

TEST_F(FileIoTest, WriteThenReadRoundTripsBinaryBytes) {
  const std::string bytes("a\0b\r\n\xff\x93", 7);
  ASSERT_TRUE(WriteFileAtomically(PathFor("f.bin"), bytes).ok());
  Expected<std::string> read = ReadFileToString(PathFor("f.bin"));
  ASSERT_TRUE(read.ok()) << read.status().message();
  EXPECT_EQ(*read, bytes);
}

TEST_F(FileIoTest, WriteLeavesNoTemporaryFileBehind) {
  ASSERT_TRUE(WriteFileAtomically(PathFor("out.txt"), "first").ok());
  ASSERT_TRUE(WriteFileAtomically(PathFor("out.txt"), "second, longer").ok());
  EXPECT_EQ(DirectoryEntries(), std::vector<std::string>{"out.txt"});
  EXPECT_EQ(*ReadFileToString(PathFor("out.txt")), "second, longer");
}

TEST_F(FileIoTest, WriteEmptyFile) {
  ASSERT_TRUE(WriteFileAtomically(PathFor("empty"), "").ok());
  EXPECT_EQ(*ReadFileToString(PathFor("empty")), "");
}

TEST_F(FileIoTest, WriteIntoMissingDirectoryFailsWithoutCreatingTheFile) {
  const std::string path = PathFor("no_such_dir/out.npy");
  ExpectError(WriteFileAtomically(path, "data"), {path, "No such file or directory"});
  EXPECT_FALSE(fs::exists(path));
  EXPECT_TRUE(DirectoryEntries().empty());
}

TEST_F(FileIoTest, FailedRenameRemovesTheTemporaryFile) {
  // A directory where the file goes is found after the temporary file has been written.
  fs::create_directory(PathFor("target"));
  ExpectError(WriteFileAtomically(PathFor("target"), "data"), {PathFor("target"), "cannot be replaced: it is a directory"});
  EXPECT_EQ(DirectoryEntries(), std::vector<std::string>{"target"});
  EXPECT_TRUE(fs::is_directory(PathFor("target")));
}

// Only regular files are read: a device never ends and a FIFO would block the open forever.
TEST_F(TempDirTest, SpecialFilesAreRefusedWithoutBlocking) {
  ExpectError(ReadFileToString("/dev/zero"), {"/dev/zero: expected a regular file, found a character device"});
  ExpectError(ReadNpy("/dev/zero"), {"/dev/zero: expected a regular file, found a character device"});
  ExpectError(SafetensorsFile::Open("/dev/null"), {"/dev/null: expected a regular file, found a character device"});
  const std::string fifo = PathFor("pipe");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  ExpectError(ReadFileToString(fifo), {fifo + ": expected a regular file, found a FIFO (named pipe)"});
  ExpectError(CheckRegularFile(fifo), {"a FIFO (named pipe)"});
  ExpectError(ReadFileToString(dir_.string()), {"expected a regular file, found a directory"});
  EXPECT_TRUE(CheckRegularFile(__FILE__).ok());
}

// A model and its weights are written together: when one cannot be written, neither replaces
// the older pair.
TEST_F(TempDirTest, WriteFilesAtomicallyChangesNoneOnFailure) {
  const std::string model = PathFor("m.pbtxt"), weights = PathFor("m.safetensors");
  ASSERT_TRUE(WriteFileAtomically(model, "old model").ok());
  ASSERT_TRUE(WriteFileAtomically(weights, "old weights").ok());
  const std::string missing = PathFor("no/such/dir/m.pbtxt");
  EXPECT_FALSE(WriteFilesAtomically({{weights, "new weights"}, {missing, "new model"}}).ok());
  EXPECT_EQ(*ReadFileToString(weights), "old weights");
  EXPECT_EQ(DirectoryEntries(), (std::vector<std::string>{"m.pbtxt", "m.safetensors"}));  // no temporary left
  ASSERT_TRUE(WriteFilesAtomically({{weights, "new weights"}, {model, "new model"}}).ok());
  EXPECT_EQ(*ReadFileToString(weights), "new weights");
  EXPECT_EQ(*ReadFileToString(model), "new model");
  RemoveTemporaryFiles();  // nothing in flight: removes nothing
  EXPECT_EQ(DirectoryEntries(), (std::vector<std::string>{"m.pbtxt", "m.safetensors"}));
}

TEST_F(FileIoTest, ReadMissingFileFails) {
  const std::string path = PathFor("missing.bin");
  ExpectError(ReadFileToString(path), {path, "No such file or directory"});
}

// ---------------------------------------------------------------------------------------------
// .npy: known bytes

// np.array([[1, -2, 0.5], [3, 0, -0.25]], dtype='<f4') as written by np.save.
const std::string kHandBuiltNpy2x3 = std::string("\x93NUMPY\x01\x00\x76\x00", 10) +
                                     "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }" +
                                     std::string(58, ' ') + "\n" +
                                     std::string(
                                         "\x00\x00\x80\x3f"   // 1
                                         "\x00\x00\x00\xc0"   // -2
                                         "\x00\x00\x00\x3f"   // 0.5
                                         "\x00\x00\x40\x40"   // 3
                                         "\x00\x00\x00\x00"   // 0
                                         "\x00\x00\x80\xbe",  // -0.25
                                         24);

TEST(NpyTest, ParsesHandBuiltFloat32Array) {
  ASSERT_EQ(kHandBuiltNpy2x3.size(), 128u + 24u);
  Expected<FloatTensor> tensor = ParseNpy(kHandBuiltNpy2x3, "hand.npy");
  ASSERT_TRUE(tensor.ok()) << tensor.status().message();
  EXPECT_EQ(tensor->shape, (std::vector<int64_t>{2, 3}));
  EXPECT_EQ(tensor->data, (std::vector<float>{1, -2, 0.5, 3, 0, -0.25}));
}

TEST_F(TempDirTest, WriteNpyProducesNumpyLayoutByteForByte) {
  const FloatTensor tensor{{2, 3}, {1, -2, 0.5, 3, 0, -0.25}};
  ASSERT_TRUE(WriteNpy(PathFor("t.npy"), tensor).ok());
  Expected<std::string> bytes = ReadFileToString(PathFor("t.npy"));
  ASSERT_TRUE(bytes.ok());
  EXPECT_EQ(*bytes, kHandBuiltNpy2x3);
}

TEST_F(TempDirTest, WriteNpyAlignsDataTo64BytesForEveryRank) {
  for (const std::vector<int64_t>& shape :
       {std::vector<int64_t>{}, {5}, {0}, {3, 0}, {4, 39, 2, 250}, {1, 1, 1, 1, 1, 1, 1, 1, 1}}) {
    FloatTensor tensor{shape, {}};
    tensor.data.resize(static_cast<size_t>(tensor.num_elements()));
    ASSERT_TRUE(WriteNpy(PathFor("a.npy"), tensor).ok());
    const std::string bytes = *ReadFileToString(PathFor("a.npy"));
    const size_t header_length =
        static_cast<unsigned char>(bytes[8]) | (static_cast<unsigned char>(bytes[9]) << 8);
    SCOPED_TRACE(bytes.substr(10, header_length));
    EXPECT_EQ((10 + header_length) % 64, 0u);
    EXPECT_EQ(bytes[10 + header_length - 1], '\n');
    EXPECT_EQ(bytes.size(), 10 + header_length + tensor.data.size() * 4);
  }
}

TEST_F(TempDirTest, NpyRoundTripsScalarVectorEmptyAndRank4) {
  const std::vector<FloatTensor> cases = {
      {{}, {42.5f}},
      {{4}, {1, 2, 3, 4}},
      {{0}, {}},
      {{2, 0, 3}, {}},
      {{1, 2, 2, 3}, {0, 1, 0, 1, 1, 1, 0, 0, -1e30f, 1e-30f, 3.14159f, -0.0f}},
  };
  for (const FloatTensor& tensor : cases) {
    ASSERT_TRUE(WriteNpy(PathFor("r.npy"), tensor).ok());
    Expected<FloatTensor> read = ReadNpy(PathFor("r.npy"));
    ASSERT_TRUE(read.ok()) << read.status().message();
    EXPECT_EQ(read->shape, tensor.shape);
    EXPECT_EQ(read->data, tensor.data);
  }
  EXPECT_EQ(DirectoryEntries(), std::vector<std::string>{"r.npy"});
}

TEST(NpyTest, ParsesVersions2And3WithFourByteHeaderLength) {
  for (int major : {2, 3}) {
    Expected<FloatTensor> tensor =
        ParseNpy(Npy(major, NpyHeader("<f4", "(2,)"), FloatBytes({7, 8})), "v.npy");
    ASSERT_TRUE(tensor.ok()) << tensor.status().message();
    EXPECT_EQ(tensor->shape, std::vector<int64_t>{2});
    EXPECT_EQ(tensor->data, (std::vector<float>{7, 8}));
  }
}

TEST(NpyTest, AcceptsDoubleQuotesAndCompactSpacing) {
  Expected<FloatTensor> tensor = ParseNpy(
      Npy(1, "{\"shape\":(1,2),\"fortran_order\":False,\"descr\":\"<f4\"}", FloatBytes({1, 2})),
      "q.npy");
  ASSERT_TRUE(tensor.ok()) << tensor.status().message();
  EXPECT_EQ(tensor->shape, (std::vector<int64_t>{1, 2}));
}

TEST(NpyTest, ConvertsSupportedDtypesToFloat) {
  struct Case {
    std::string descr;
    std::string data;
    std::vector<float> expected;
  };
  const std::vector<Case> cases = {
      {"<f8", DoubleBytes({1.5, -2.25, 1e10}), {1.5f, -2.25f, 1e10f}},
      {"|u1", std::string("\x00\x01\xff", 3), {0, 1, 255}},
      {"|b1", std::string("\x00\x01\x02", 3), {0, 1, 1}},
      {"<i4",
       LittleEndian(5, 4) + LittleEndian(0xffffffff, 4) + LittleEndian(0x80000000, 4),
       {5, -1, -2147483648.0f}},
      {"<i8",
       LittleEndian(7, 8) + LittleEndian(~uint64_t{0}, 8) + LittleEndian(uint64_t{1} << 40, 8),
       {7, -1, 1099511627776.0f}},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.descr);
    Expected<FloatTensor> tensor = ParseNpy(Npy(1, NpyHeader(c.descr, "(3,)"), c.data), "d.npy");
    ASSERT_TRUE(tensor.ok()) << tensor.status().message();
    EXPECT_EQ(tensor->data, c.expected);
  }
}

// ---------------------------------------------------------------------------------------------
// .npy: rejections

TEST(NpyRejectTest, BadMagic) {
  std::string bytes = kHandBuiltNpy2x3;
  bytes[1] = 'X';
  ExpectError(ParseNpy(bytes, "magic.npy"), {"magic.npy", "magic"});
  ExpectError(ParseNpy("", "empty.npy"), {"empty.npy", "magic"});
}

TEST(NpyRejectTest, UnknownVersion) {
  std::string bytes = kHandBuiltNpy2x3;
  bytes[6] = 4;
  ExpectError(ParseNpy(bytes, "ver.npy"), {"ver.npy", "version 4.0"});
  bytes[6] = 1;
  bytes[7] = 1;
  ExpectError(ParseNpy(bytes, "ver.npy"), {"ver.npy", "version 1.1"});
}

TEST(NpyRejectTest, TruncatedPrefixAndHeader) {
  ExpectError(ParseNpy(kHandBuiltNpy2x3.substr(0, 7), "p.npy"), {"p.npy", "truncated"});
  ExpectError(ParseNpy(kHandBuiltNpy2x3.substr(0, 9), "p.npy"), {"p.npy", "truncated"});
  ExpectError(ParseNpy(kHandBuiltNpy2x3.substr(0, 100), "h.npy"),
              {"h.npy", "truncated", "header length is 118", "only 90"});
}

TEST(NpyRejectTest, TruncatedData) {
  ExpectError(ParseNpy(kHandBuiltNpy2x3.substr(0, 128 + 20), "x.npy"),
              {"x.npy", "2*3 float32 = 24 bytes of data, file has 20", "truncated"});
  ExpectError(ParseNpy(Npy(1, NpyHeader("<f8", "()"), "abc"), "s.npy"),
              {"s.npy", "scalar float64 = 8 bytes of data, file has 3", "truncated"});
}

TEST(NpyRejectTest, TrailingData) {
  ExpectError(ParseNpy(kHandBuiltNpy2x3 + "junk", "x.npy"),
              {"x.npy", "24 bytes of data, file has 28", "trailing"});
}

TEST(NpyRejectTest, FortranOrder) {
  ExpectError(
      ParseNpy(Npy(1, NpyHeader("<f4", "(2, 3)", "True"), FloatBytes({1, 2, 3, 4, 5, 6})), "f.npy"),
      {"f.npy", "fortran_order"});
}

TEST(NpyRejectTest, BigEndian) {
  ExpectError(ParseNpy(Npy(1, NpyHeader(">f4", "(2,)"), FloatBytes({1, 2})), "be.npy"),
              {"be.npy", "'>f4'", "big-endian"});
}

TEST(NpyRejectTest, UnsupportedDtype) {
  ExpectError(ParseNpy(Npy(1, NpyHeader("<c8", "(1,)"), std::string(8, '\0')), "c.npy"),
              {"c.npy", "unsupported dtype '<c8'", "<f4"});
}

TEST(NpyRejectTest, AbsurdShapeIsRejectedBeforeAllocating) {
  ExpectError(ParseNpy(Npy(1, NpyHeader("<f4", "(1099511627776,)"), ""), "big.npy"),
              {"big.npy", "[1099511627776]", "more than 2147483648 elements"});
  // Each dimension fits, but the product overflows 64 bits.
  ExpectError(ParseNpy(Npy(1, NpyHeader("<f4", "(4294967296, 4294967296, 4294967296)"), ""),
                       "overflow.npy"),
              {"overflow.npy", "more than 2147483648 elements"});
  ExpectError(ParseNpy(Npy(1, NpyHeader("<f4", "(99999999999999999999999,)"), ""), "digits.npy"),
              {"digits.npy", "does not fit in 64 bits"});
}

TEST(NpyRejectTest, ZeroDimensionDoesNotHideAHugeExtent) {
  // No element, but 2^40 "samples" to loop over.
  ExpectError(ParseNpy(Npy(1, NpyHeader("<f4", "(1099511627776, 0)"), ""), "zero.npy"),
              {"zero.npy", "shape [1099511627776, 0] has more than 2147483648 elements (the limit), counting each zero "
                           "dimension as 1"});
  Expected<FloatTensor> empty = ParseNpy(Npy(1, NpyHeader("<f4", "(3, 0)"), ""), "small.npy");
  ASSERT_TRUE(empty.ok()) << empty.status().message();
  EXPECT_EQ(empty->shape, (std::vector<int64_t>{3, 0}));
}

TEST(NpyRejectTest, KeyGivenTwice) {
  ExpectError(ParseNpy(Npy(1, "{'descr': '<f4', 'fortran_order': False, 'shape': (2,), 'shape': (1,), }\n",
                           FloatBytes({1, 2})),
                       "twice.npy"),
              {"twice.npy", "header has the key 'shape' twice"});
  ExpectError(ParseNpy(Npy(1, "{'descr': '<f4', 'descr': '<f4', 'fortran_order': False, 'shape': (2,), }\n",
                           FloatBytes({1, 2})),
                       "descr.npy"),
              {"descr.npy", "header has the key 'descr' twice"});
}

TEST(NpyRejectTest, TooManyDimensions) {
  std::string shape = "(";
  for (int i = 0; i < 33; ++i) shape += "1, ";
  ExpectError(ParseNpy(Npy(1, NpyHeader("<f4", shape + ")"), FloatBytes({1})), "rank.npy"),
              {"rank.npy", "header has a shape of more than 32 dimensions"});
}

TEST(NpyRejectTest, MalformedHeader) {
  struct Case {
    std::string header;
    std::string expected;
  };
  const std::vector<Case> cases = {
      {"{'descr': '<f4', 'fortran_order': False}", "no 'shape' key"},
      {"{'shape': (1,), 'fortran_order': False}", "no 'descr' key"},
      {"{'descr': '<f4', 'shape': (1,)}", "no 'fortran_order' key"},
      {"{'descr': '<f4', 'fortran_order': False, 'shape': (1,), 'extra': 1}",
       "unexpected key 'extra'"},
      {"{'descr': '<f4', 'fortran_order': maybe, 'shape': (1,)}", "expected True or False"},
      {"{'descr': '<f4', 'fortran_order': False, 'shape': (-1,)}", "non-negative integer"},
      {"{'descr': '<f4', 'fortran_order': False, 'shape': [1]}", "'(' starting the shape"},
      {"{'descr: '<f4'", "malformed header"},
      {"not a dict", "expected '{'"},
      {"{'descr': '<f4', 'fortran_order': False, 'shape': (1,)} trailing", "end of header"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.header);
    ExpectError(ParseNpy(Npy(1, c.header, FloatBytes({1})), "m.npy"), {"m.npy", c.expected});
  }
}

TEST_F(TempDirTest, ReadNpyMissingFile) {
  const std::string path = PathFor("absent.npy");
  ExpectError(ReadNpy(path), {path, "No such file or directory"});
}

TEST_F(TempDirTest, WriteNpyRejectsDataThatDoesNotMatchShape) {
  const std::string path = PathFor("bad.npy");
  ExpectError(WriteNpy(path, FloatTensor{{2, 3}, {1, 2, 3}}),
              {path, "[2, 3] has 6 elements but data has 3"});
  ExpectError(WriteNpy(path, FloatTensor{{-1}, {}}), {path, "negative"});
  EXPECT_TRUE(DirectoryEntries().empty());
}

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
