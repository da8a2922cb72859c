// The torch zip archive layer on hand-built archives: tensors found through
// data.pkl, offsets and strides honoured, and every malformed case named.
// torch_archive.h is internal to ugs_formats_scaffold and included by path.
#include "../../../formats/src/torch_archive.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "formats/scaffold/scaffold_test_util.h"

namespace ugs::torch_archive {
namespace {

using scaffold_test::FailsWith;
using scaffold_test::FloatBytes;
using scaffold_test::PickleWriter;
using scaffold_test::TempDir;
using scaffold_test::WriteZip;

// {'<name>': tensor, ...} as data.pkl; each tensor writes its own record.
struct Entry {
  std::string name;
  std::string key;
  std::int64_t numel, offset;
  std::vector<std::int64_t> sizes, strides;
  std::string type = "FloatStorage";
};

std::string DictPickle(const std::vector<Entry>& entries) {
  PickleWriter w;
  w.Proto(2).Op('}').Op('(');
  for (const Entry& e : entries) w.Str(e.name).Tensor(e.key, e.numel, e.offset, e.sizes, e.strides, e.type);
  return w.Op('u').Stop();
}

class TorchArchiveTest : public ::testing::Test {
 protected:
  std::string Write(const std::vector<Entry>& entries, const std::vector<float>& storage, bool deflate = false) {
    WriteZip(path_, {{"archive/data.pkl", DictPickle(entries)}, {"archive/data/0", FloatBytes(storage)},
                     {"archive/version", "3\n"}},
             deflate);
    return path_;
  }
  std::vector<float> Read(const std::string& name) {
    const Archive archive(path_);
    const TensorRef t = ParseTensor(*archive.root().Get(name), path_, name);
    return archive.ReadFloats(t, name);
  }

  TempDir dir_;
  std::string path_ = dir_.Path("t.pth");
};

TEST_F(TorchArchiveTest, ContiguousStridedOffsetAndScalarTensors) {
  Write({{"a", "0", 6, 0, {2, 3}, {3, 1}}, {"t", "0", 6, 1, {2, 2}, {1, 3}}, {"s", "0", 6, 4, {}, {}},
         {"b", "0", 6, 0, {3, 2}, {0, 1}}},
        {0, 1, 2, 3, 4, 5});
  EXPECT_EQ(Read("a"), (std::vector<float>{0, 1, 2, 3, 4, 5}));
  EXPECT_EQ(Read("t"), (std::vector<float>{1, 4, 2, 5}));  // element (i, j) at 1 + i + 3 j
  EXPECT_EQ(Read("s"), (std::vector<float>{4}));
  EXPECT_EQ(Read("b"), (std::vector<float>{0, 1, 0, 1, 0, 1}));  // stride 0: a broadcast row
  const Archive archive(path_);
  const TensorRef t = ParseTensor(*archive.root().Get("t"), path_, "t");
  EXPECT_EQ(t.storage_key, "0");
  EXPECT_EQ(t.location, "cpu");
  EXPECT_EQ(t.ShapeString(), "[2, 2]");
}

TEST_F(TorchArchiveTest, DeflatedEntriesAndOtherFolderNames) {
  WriteZip(path_, {{"checkpoints/data.pkl", DictPickle({{"a", "0", 3, 0, {3}, {1}}})},
                   {"checkpoints/data/0", FloatBytes({1.5f, -2, 3})}},
           true);
  EXPECT_EQ(Read("a"), (std::vector<float>{1.5f, -2, 3}));
}

TEST_F(TorchArchiveTest, ByteOrderEntryOfNewerPyTorch) {
  const std::string pkl = DictPickle({{"a", "0", 2, 0, {2}, {1}}});
  WriteZip(path_, {{"archive/data.pkl", pkl}, {"archive/byteorder", "little"}, {"archive/data/0", FloatBytes({1, 2})}});
  EXPECT_EQ(Read("a"), (std::vector<float>{1, 2}));
  WriteZip(path_, {{"archive/data.pkl", pkl}, {"archive/byteorder", "big"}, {"archive/data/0", FloatBytes({1, 2})}});
  EXPECT_TRUE(FailsWith([&] { Archive a(path_); }, path_, "byteorder", {"'big'-endian"}));
}

TEST_F(TorchArchiveTest, WrongDtype) {
  Write({{"a", "0", 3, 0, {3}, {1}, "DoubleStorage"}}, {0, 1, 2, 3, 4, 5});
  EXPECT_TRUE(FailsWith([&] { Read("a"); }, path_, "a", {"dtype is torch.DoubleStorage", "float32"}));
}

TEST_F(TorchArchiveTest, ViewBeyondStorage) {
  Write({{"a", "0", 6, 0, {3, 3}, {3, 1}}, {"o", "0", 6, 6, {1}, {1}}, {"h", "0", 6, 0, {2}, {std::int64_t{1} << 62}}},
        {0, 1, 2, 3, 4, 5});
  EXPECT_TRUE(FailsWith([&] { Read("a"); }, path_, "a", {"reaches beyond the storage of 6 elements"}));
  EXPECT_TRUE(FailsWith([&] { Read("o"); }, path_, "o", {"offset 6 is beyond"}));
  EXPECT_TRUE(FailsWith([&] { Read("h"); }, path_, "h", {"reaches beyond"}));
}

TEST_F(TorchArchiveTest, StorageEntryOfTheWrongSize) {
  Write({{"a", "0", 6, 0, {6}, {1}}}, {0, 1, 2, 3, 4});
  EXPECT_TRUE(FailsWith([&] { Read("a"); }, path_, "a", {"storage data/0 holds 20 bytes, expected 6 floats"}));
}

TEST_F(TorchArchiveTest, MissingStorageEntry) {
  Write({{"a", "9", 6, 0, {6}, {1}}}, {0, 1, 2, 3, 4, 5});
  EXPECT_TRUE(FailsWith([&] { Read("a"); }, path_, "a", {"no entry <folder>/data/9"}));
}

TEST_F(TorchArchiveTest, NonFiniteValuesNameTheElement) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  Write({{"a", "0", 6, 0, {2, 3}, {3, 1}}}, {0, 1, 2, 3, nan, 5});
  EXPECT_TRUE(FailsWith([&] { Read("a"); }, path_, "a", {"element 4 (index [1, 1]) is nan"}));
  Write({{"a", "0", 6, 0, {6}, {1}}}, {0, std::numeric_limits<float>::infinity(), 2, 3, 4, 5});
  EXPECT_TRUE(FailsWith([&] { Read("a"); }, path_, "a", {"element 1", "inf"}));
}

TEST_F(TorchArchiveTest, NotATensor) {
  PickleWriter w;
  w.Proto(2).Op('}').Str("a").Int(5).Op('s');
  WriteZip(path_, {{"archive/data.pkl", w.Stop()}});
  const Archive archive(path_);
  EXPECT_TRUE(FailsWith([&] { ParseTensor(*archive.root().Get("a"), path_, "a"); }, path_, "a",
                        {"is a int 5, not a tensor"}));
}

TEST_F(TorchArchiveTest, MissingOrDuplicatedDataPkl) {
  WriteZip(path_, {{"archive/data/0", FloatBytes({1})}, {"archive/version", "3\n"}});
  EXPECT_TRUE(FailsWith([&] { Archive a(path_); }, path_, "data.pkl", {"no entry <folder>/data.pkl"}));
  const std::string pkl = DictPickle({});
  WriteZip(path_, {{"one/data.pkl", pkl}, {"two/data.pkl", pkl}});
  EXPECT_TRUE(FailsWith([&] { Archive a(path_); }, path_, "data.pkl", {"2 entries"}));
}

TEST_F(TorchArchiveTest, BadPickleInsideTheArchiveNamesTheEntry) {
  WriteZip(path_, {{"archive/data.pkl", std::string("\x80\x02\xfe.", 4)}});
  EXPECT_TRUE(FailsWith([&] { Archive a(path_); }, path_, "archive/data.pkl", {"unknown pickle opcode 0xfe at byte 2"}));
}

TEST_F(TorchArchiveTest, NotAZipTruncatedAndLegacy) {
  scaffold_test::WriteFile(path_, "hello, not a zip");
  EXPECT_TRUE(FailsWith([&] { Archive a(path_); }, path_, "file", {"not a zip archive"}));
  scaffold_test::WriteFile(path_, std::string("\x80\x02\x8a\x0a", 4));
  EXPECT_TRUE(FailsWith([&] { Archive a(path_); }, path_, "file", {"legacy"}));
  Write({{"a", "0", 6, 0, {6}, {1}}}, {0, 1, 2, 3, 4, 5});
  const std::string whole = scaffold_test::ReadFile(path_);
  scaffold_test::WriteFile(path_, whole.substr(0, whole.size() / 2));
  EXPECT_TRUE(FailsWith([&] { Archive a(path_); }, path_, "file", {"truncated or corrupt zip archive"}));
  EXPECT_TRUE(FailsWith([&] { Archive a(dir_.Path("absent.pt")); }, dir_.Path("absent.pt"), "file", {"missing"}));
}

TEST_F(TorchArchiveTest, CorruptedEntryFailsItsCrc) {
  Write({{"a", "0", 6, 0, {6}, {1}}}, {0, 1, 2, 3, 4, 5});
  std::string whole = scaffold_test::ReadFile(path_);
  const std::string needle = FloatBytes({3, 4});
  const std::size_t at = whole.find(needle);
  ASSERT_NE(at, std::string::npos);
  whole[at] ^= 0x01;  // one flipped bit in the stored storage bytes
  scaffold_test::WriteFile(path_, whole);
  EXPECT_TRUE(FailsWith([&] { Read("a"); }, path_, "a", {"CRC"}));
}

}  // namespace
}  // namespace ugs::torch_archive
