// The pickle machine on hand-written byte strings: the two CPython pickles
// below, then opcode by opcode (memo, nesting, torch's tensor records) and the
// errors. pickle.h is internal to ugs_formats_scaffold and included by path.
#include "../../../formats/src/pickle.h"

#include <gtest/gtest.h>

#include <string>

#include "formats/scaffold/scaffold_test_util.h"

namespace ugs::pickle {
namespace {

using scaffold_test::FailsWith;
using scaffold_test::PickleWriter;

const std::string kFile = "memory.pt";
const std::string kField = "archive/data.pkl";

template <std::size_t N>
std::string Bytes(const char (&literal)[N]) {
  return std::string(literal, N - 1);
}

Document Load(const std::string& bytes) { return Parse(bytes, kFile, kField); }

// kObject = {'ints': [0, 255, 256, 65535, 65536, -1, -70000, 2**40, -2**40], 'f': 1.5, 'n': None,
//            't': True, 'fa': False, 'tup': ('a', ('b', 'c'), ()), 'shared1': s, 'shared2': s,
//            'by': b'\x00\x01', 'od': OrderedDict([('k', 1)]), 'set': {3}}  with s = [7]
// pickle.dumps(kObject, protocol=2) with CPython 3.11
constexpr char kProtocol2[] =
    "\x80\x02\x7d\x71\x00\x28\x58\x04\x00\x00\x00\x69\x6e\x74\x73\x71\x01\x5d\x71\x02\x28\x4b\x00\x4b\xff\x4d"
    "\x00\x01\x4d\xff\xff\x4a\x00\x00\x01\x00\x4a\xff\xff\xff\xff\x4a\x90\xee\xfe\xff\x8a\x06\x00\x00\x00\x00"
    "\x00\x01\x8a\x06\x00\x00\x00\x00\x00\xff\x65\x58\x01\x00\x00\x00\x66\x71\x03\x47\x3f\xf8\x00\x00\x00\x00"
    "\x00\x00\x58\x01\x00\x00\x00\x6e\x71\x04\x4e\x58\x01\x00\x00\x00\x74\x71\x05\x88\x58\x02\x00\x00\x00\x66"
    "\x61\x71\x06\x89\x58\x03\x00\x00\x00\x74\x75\x70\x71\x07\x58\x01\x00\x00\x00\x61\x71\x08\x58\x01\x00\x00"
    "\x00\x62\x71\x09\x58\x01\x00\x00\x00\x63\x71\x0a\x86\x71\x0b\x29\x87\x71\x0c\x58\x07\x00\x00\x00\x73\x68"
    "\x61\x72\x65\x64\x31\x71\x0d\x5d\x71\x0e\x4b\x07\x61\x58\x07\x00\x00\x00\x73\x68\x61\x72\x65\x64\x32\x71"
    "\x0f\x68\x0e\x58\x02\x00\x00\x00\x62\x79\x71\x10\x63\x5f\x63\x6f\x64\x65\x63\x73\x0a\x65\x6e\x63\x6f\x64"
    "\x65\x0a\x71\x11\x58\x02\x00\x00\x00\x00\x01\x71\x12\x58\x06\x00\x00\x00\x6c\x61\x74\x69\x6e\x31\x71\x13"
    "\x86\x71\x14\x52\x71\x15\x58\x02\x00\x00\x00\x6f\x64\x71\x16\x63\x63\x6f\x6c\x6c\x65\x63\x74\x69\x6f\x6e"
    "\x73\x0a\x4f\x72\x64\x65\x72\x65\x64\x44\x69\x63\x74\x0a\x71\x17\x29\x52\x71\x18\x58\x01\x00\x00\x00\x6b"
    "\x71\x19\x4b\x01\x73\x58\x03\x00\x00\x00\x73\x65\x74\x71\x1a\x63\x5f\x5f\x62\x75\x69\x6c\x74\x69\x6e\x5f"
    "\x5f\x0a\x73\x65\x74\x0a\x71\x1b\x5d\x71\x1c\x4b\x03\x61\x85\x71\x1d\x52\x71\x1e\x75\x2e";

// pickle.dumps(kObject, protocol=4) with CPython 3.11
constexpr char kProtocol4[] =
    "\x80\x04\x95\xcb\x00\x00\x00\x00\x00\x00\x00\x7d\x94\x28\x8c\x04\x69\x6e\x74\x73\x94\x5d\x94\x28\x4b\x00"
    "\x4b\xff\x4d\x00\x01\x4d\xff\xff\x4a\x00\x00\x01\x00\x4a\xff\xff\xff\xff\x4a\x90\xee\xfe\xff\x8a\x06\x00"
    "\x00\x00\x00\x00\x01\x8a\x06\x00\x00\x00\x00\x00\xff\x65\x8c\x01\x66\x94\x47\x3f\xf8\x00\x00\x00\x00\x00"
    "\x00\x8c\x01\x6e\x94\x4e\x8c\x01\x74\x94\x88\x8c\x02\x66\x61\x94\x89\x8c\x03\x74\x75\x70\x94\x8c\x01\x61"
    "\x94\x8c\x01\x62\x94\x8c\x01\x63\x94\x86\x94\x29\x87\x94\x8c\x07\x73\x68\x61\x72\x65\x64\x31\x94\x5d\x94"
    "\x4b\x07\x61\x8c\x07\x73\x68\x61\x72\x65\x64\x32\x94\x68\x0e\x8c\x02\x62\x79\x94\x43\x02\x00\x01\x94\x8c"
    "\x02\x6f\x64\x94\x8c\x0b\x63\x6f\x6c\x6c\x65\x63\x74\x69\x6f\x6e\x73\x94\x8c\x0b\x4f\x72\x64\x65\x72\x65"
    "\x64\x44\x69\x63\x74\x94\x93\x94\x29\x52\x94\x8c\x01\x6b\x94\x4b\x01\x73\x8c\x03\x73\x65\x74\x94\x8f\x94"
    "\x28\x4b\x03\x90\x75\x2e";

void ExpectObject(const Document& doc, bool protocol4) {
  const Value& root = doc.root();
  ASSERT_EQ(root.kind, Kind::kDict);
  const Value* ints = root.Get("ints");
  ASSERT_NE(ints, nullptr);
  ASSERT_EQ(ints->kind, Kind::kList);
  const std::int64_t expected[] = {0, 255, 256, 65535, 65536, -1, -70000, std::int64_t{1} << 40, -(std::int64_t{1} << 40)};
  ASSERT_EQ(ints->items.size(), std::size(expected));
  for (std::size_t i = 0; i < std::size(expected); ++i) {
    EXPECT_EQ(ints->items[i]->kind, Kind::kInt);
    EXPECT_EQ(ints->items[i]->integer, expected[i]) << i;
  }
  EXPECT_EQ(root.Get("f")->real, 1.5);
  EXPECT_EQ(root.Get("n")->kind, Kind::kNone);
  EXPECT_TRUE(root.Get("t")->boolean);
  EXPECT_FALSE(root.Get("fa")->boolean);
  const Value* tup = root.Get("tup");
  ASSERT_EQ(tup->kind, Kind::kTuple);
  ASSERT_EQ(tup->items.size(), 3u);
  EXPECT_EQ(tup->items[0]->text, "a");
  ASSERT_EQ(tup->items[1]->items.size(), 2u);
  EXPECT_EQ(tup->items[1]->items[1]->text, "c");
  EXPECT_EQ(tup->items[2]->kind, Kind::kTuple);
  EXPECT_TRUE(tup->items[2]->items.empty());
  // BINPUT/BINGET (protocol 2) and MEMOIZE/BINGET (protocol 4) share one node.
  EXPECT_EQ(root.Get("shared1"), root.Get("shared2"));
  EXPECT_EQ(root.Get("shared1")->items.at(0)->integer, 7);
  const Value* od = root.Get("od");
  ASSERT_EQ(od->kind, Kind::kDict);  // OrderedDict() is a dict
  EXPECT_EQ(od->Get("k")->integer, 1);
  if (protocol4) {
    EXPECT_EQ(root.Get("by")->kind, Kind::kBytes);
    EXPECT_EQ(root.Get("by")->text, std::string("\x00\x01", 2));
    ASSERT_EQ(root.Get("set")->kind, Kind::kSet);
    EXPECT_EQ(root.Get("set")->items.at(0)->integer, 3);
  } else {  // protocol 2 spells bytes and sets as calls, kept as records
    EXPECT_EQ(root.Get("by")->QualifiedName(), "_codecs.encode");
    EXPECT_EQ(root.Get("set")->QualifiedName(), "__builtin__.set");
  }
}

TEST(PickleTest, ReadsCPythonProtocol2) { ExpectObject(Load(Bytes(kProtocol2)), false); }

TEST(PickleTest, ReadsCPythonProtocol4WithFrameMemoizeAndStackGlobal) { ExpectObject(Load(Bytes(kProtocol4)), true); }

TEST(PickleTest, LongBinPutAndLongBinGetShareNodes) {
  PickleWriter w;
  w.Proto(2).Op('(').Str("x").Op('r').Raw(std::string("\x10\x27\x00\x00", 4));  // LONG_BINPUT 10000
  w.Op('j').Raw(std::string("\x10\x27\x00\x00", 4)).Op('t');                    // LONG_BINGET 10000
  const Document doc = Load(w.Stop());
  ASSERT_EQ(doc.root().items.size(), 2u);
  EXPECT_EQ(doc.root().items[0], doc.root().items[1]);
  EXPECT_EQ(doc.root().items[1]->text, "x");
}

TEST(PickleTest, NestedTuplesFromMarkAndTupleN) {
  PickleWriter w;
  w.Proto(2).Op('(').Int(1).Int(2).Op(0x86).Op(')').Int(3).Op(0x85).Op(0x87);
  // TUPLE3 takes (1, 2), () and (3,); the MARK stays below and TUPLE closes it.
  w.Op('t');
  const Document doc = Load(w.Stop());
  const Value& outer = doc.root();
  ASSERT_EQ(outer.kind, Kind::kTuple);
  ASSERT_EQ(outer.items.size(), 1u);
  const Value& three = *outer.items[0];
  ASSERT_EQ(three.items.size(), 3u);
  EXPECT_EQ(three.items[0]->items[1]->integer, 2);
  EXPECT_TRUE(three.items[1]->items.empty());
  EXPECT_EQ(three.items[2]->items[0]->integer, 3);
}

TEST(PickleTest, TorchModuleObjectWithTensorAttribute) {
  // What torch.jit.save writes for a Linear: NEWOBJ, then BUILD with an attribute dict.
  PickleWriter w;
  w.Proto(2).Global("__torch__.torch.nn.modules.linear.___torch_mangle_3", "Linear").Put(0).Op(')').Op(0x81);
  w.Op('}').Op('(').Str("training").Op(0x89).Str("weight");
  w.Tensor("7", 12, 2, {3, 2}, {1, 3}, "FloatStorage", "cuda:0");
  w.Op('u').Op('b');
  const Document doc = Load(w.Stop());
  const Value& linear = doc.root();
  ASSERT_EQ(linear.kind, Kind::kCall);
  EXPECT_EQ(linear.QualifiedName(), "__torch__.torch.nn.modules.linear.___torch_mangle_3.Linear");
  EXPECT_FALSE(linear.Get("training")->boolean);
  const Value* weight = linear.Get("weight");
  ASSERT_NE(weight, nullptr);
  EXPECT_EQ(weight->QualifiedName(), "torch._utils._rebuild_tensor_v2");
  const Value& args = *weight->args;
  ASSERT_EQ(args.items.size(), 6u);
  const Value& pid = *args.items[0];
  ASSERT_EQ(pid.kind, Kind::kPersistentId);
  EXPECT_EQ(pid.args->items.at(0)->text, "storage");
  EXPECT_TRUE(pid.args->items.at(1)->IsGlobal("torch", "FloatStorage"));
  EXPECT_EQ(pid.args->items.at(2)->text, "7");
  EXPECT_EQ(pid.args->items.at(3)->text, "cuda:0");
  EXPECT_EQ(pid.args->items.at(4)->integer, 12);
  EXPECT_EQ(args.items[1]->integer, 2);
  EXPECT_EQ(args.items[3]->items.at(1)->integer, 3);  // stride (1, 3): not contiguous
  EXPECT_EQ(linear.Get("bias"), nullptr);
}

TEST(PickleTest, OrderedDictWithBuildMetadataStaysADict) {
  // torch.save's state dict: OrderedDict() REDUCE, SETITEMS, then BUILD({'_metadata': ...}).
  PickleWriter w;
  w.Proto(2).Global("collections", "OrderedDict").Put(0).Op(')').Op('R').Op('(').Str("0.bias").Int(5).Op('u');
  w.Op('}').Str("_metadata").GetMemo(0).Op(')').Op('R').Op('s').Op('b');
  const Document doc = Load(w.Stop());
  ASSERT_EQ(doc.root().kind, Kind::kDict);
  EXPECT_EQ(doc.root().Get("0.bias")->integer, 5);
  ASSERT_NE(doc.root().state, nullptr);
  EXPECT_EQ(doc.root().state->Get("_metadata")->kind, Kind::kDict);
}

TEST(PickleTest, ProtocolZeroTextOpcodes) {
  // DICT, STRING, PUT/GET, LIST/APPEND, INT, I01 (True), LONG, FLOAT, SETITEM, POP, POP_MARK,
  // GLOBAL, DUP.
  const std::string bytes =
      "(dp0\nS'key'\np1\n(lp2\nI42\naI01\naL-7L\naF0.25\nag1\nas(I9\n01cos\nsep\np3\n020.";
  const Document doc = Load(bytes);
  ASSERT_EQ(doc.root().kind, Kind::kDict);
  ASSERT_EQ(doc.root().entries.size(), 1u);
  EXPECT_EQ(doc.root().entries[0].first->text, "key");
  const Value& list = *doc.root().entries[0].second;
  ASSERT_EQ(list.items.size(), 5u);
  EXPECT_EQ(list.items[0]->integer, 42);
  EXPECT_TRUE(list.items[1]->boolean);
  EXPECT_EQ(list.items[2]->integer, -7);
  EXPECT_EQ(list.items[3]->real, 0.25);
  EXPECT_EQ(list.items[4]->text, "key");
}

TEST(PickleTest, Long1AndLong4SignExtend) {
  PickleWriter w;
  w.Proto(2).Op('(').Op(0x8a).Raw(std::string("\x01\xff", 2)).Op(0x8a).Raw(std::string("\x00", 1));
  w.Op(0x8b).Raw(std::string("\x02\x00\x00\x00\x00\x80", 6)).Op('t');
  const Document doc = Load(w.Stop());
  ASSERT_EQ(doc.root().items.size(), 3u);
  EXPECT_EQ(doc.root().items[0]->integer, -1);
  EXPECT_EQ(doc.root().items[1]->integer, 0);
  EXPECT_EQ(doc.root().items[2]->integer, -32768);
}

TEST(PickleTest, UnknownOpcodeNamesByteAndOffset) {
  EXPECT_TRUE(FailsWith([] { Load(std::string("\x80\x02)\xff.", 5)); }, kFile, kField,
                        {"unknown pickle opcode 0xff at byte 3"}));
}

TEST(PickleTest, UnsupportedOpcodesAreNamed) {
  EXPECT_TRUE(FailsWith([] { Load(std::string("\x80\x02\x82\x01.", 5)); }, kFile, kField,
                        {"unsupported pickle opcode 0x82 at byte 2"}));
}

TEST(PickleTest, TruncatedArgumentsAndMissingStop) {
  EXPECT_TRUE(FailsWith([] { Load(std::string("\x80\x02X\x10\x00\x00\x00" "abc", 10)); }, kFile, kField,
                        {"0x58", "truncated", "at byte 2"}));
  EXPECT_TRUE(FailsWith([] { Load(std::string("\x80\x02K", 3)); }, kFile, kField, {"truncated"}));
  EXPECT_TRUE(FailsWith([] { Load(std::string("\x80\x02)", 3)); }, kFile, kField, {"without STOP"}));
  EXPECT_TRUE(FailsWith([] { Load(std::string("\x80\x02", 2)); }, kFile, kField, {"without STOP"}));
}

TEST(PickleTest, StackAndMemoErrors) {
  EXPECT_TRUE(FailsWith([] { Load(std::string("\x80\x02R.", 4)); }, kFile, kField, {"stack underflow", "at byte 2"}));
  EXPECT_TRUE(FailsWith([] { Load(std::string("\x80\x02h\x05.", 5)); }, kFile, kField, {"memo key 5"}));
  EXPECT_TRUE(FailsWith([] { Load(std::string("\x80\x02t.", 4)); }, kFile, kField, {"without a MARK"}));
  EXPECT_TRUE(FailsWith([] { Load(std::string("\x80\x02)K\x01K\x02s.", 9)); }, kFile, kField, {"SETITEM(S) on a tuple"}));
  // A MARK hides what is below it.
  EXPECT_TRUE(FailsWith([] { Load(std::string("\x80\x02K\x01K\x02(R.", 9)); }, kFile, kField, {"stack underflow"}));
  EXPECT_TRUE(FailsWith([] { Load(std::string("\x80\x06N.", 4)); }, kFile, kField, {"protocol 6"}));
  EXPECT_TRUE(FailsWith([] { Load(std::string("\x80\x02\x8a\x09", 4)); }, kFile, kField, {"wider than 64 bits"}));
}

TEST(PickleTest, CyclesDoNotHang) {
  // l = []; l.append(l)
  const Document doc = Load(std::string("\x80\x02]q\x00h\x00" "a.", 9));
  ASSERT_EQ(doc.root().items.size(), 1u);
  EXPECT_EQ(doc.root().items[0], &doc.root());
}

TEST(PickleTest, EveryCorruptionOfARealDataPklIsAFormatErrorOrAGraph) {
  const std::string original = scaffold_test::ReadZipEntry(
      scaffold_test::FixturePath("full/point_cloud/iteration_30000/color_mlp.pt"), "data.pkl");
  ASSERT_GT(original.size(), 500u);
  EXPECT_EQ(Load(original).root().QualifiedName().substr(0, 9), "__torch__");
  int errors = 0;
  for (std::size_t i = 0; i < original.size(); ++i) {
    for (int value = 0; value < 256; value += 17) {
      std::string bytes = original;
      bytes[i] = static_cast<char>(value);
      try {
        Load(bytes);
      } catch (const FormatError&) {
        ++errors;
      }
    }
    try {
      Load(original.substr(0, i));
      ADD_FAILURE() << "a pickle cut at byte " << i << " parsed";
    } catch (const FormatError&) {
    }
  }
  EXPECT_GT(errors, 1000);
}

// Hostile pickles: DUP and GET push without consuming input, MARK and PUT
// grow their own stacks; each is capped (pickle.h) and named when exceeded.
TEST(PickleTest, StackMarkAndMemoAreCapped) {
  const std::string dups = "\x80\x02N" + std::string(kMaxStackDepth, '2') + ".";  // 2: DUP
  EXPECT_TRUE(FailsWith([&] { Load(dups); }, kFile, kField, {"stack deeper than 1048576 entries"}));
  const std::string marks = "\x80\x02" + std::string(kMaxMarks + 1, '(') + "N.";  // (: MARK
  EXPECT_TRUE(FailsWith([&] { Load(marks); }, kFile, kField, {"more than 65536 open MARKs"}));
  std::string puts = "\x80\x02N";
  for (std::uint32_t i = 0; i <= kMaxMemoEntries; ++i) {  // r: LONG_BINPUT
    puts += 'r';
    for (int b = 0; b < 4; ++b) puts.push_back(char((i >> (8 * b)) & 0xff));
  }
  EXPECT_TRUE(FailsWith([&] { Load(puts + "."); }, kFile, kField, {"memo holds more than 1048576 entries"}));
}

}  // namespace
}  // namespace ugs::pickle
