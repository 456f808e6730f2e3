// FloatTensor, atomic file writes and .npy files: hand-built bytes, round trips, every rejection.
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

}  // namespace
}  // namespace taxel
