// The PLY plumbing is internal to ugs_formats_splats; its header is included
// by path so that the parser can be tested on its own.
#include "../../../formats/src/ply_header.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <string>

#include "formats/splats/splat_test_util.h"

namespace ugs::ply {
namespace {

using test::FailsWith;

const std::string kFile = "memory.ply";

std::string Header(const std::string& body_lines,
                   const std::string& format = "binary_little_endian") {
  return "ply\nformat " + format + " 1.0\n" + body_lines + "end_header\n";
}

TEST(PlyHeaderTest, ParsesEveryScalarTypeAndAliasWithOffsets) {
  const std::string text = Header(
      "comment made by hand\nobj_info extra\nelement vertex 2\n"
      "property char a\nproperty uchar b\nproperty short c\nproperty ushort d\n"
      "property int e\nproperty uint f\nproperty float g\nproperty double h\n"
      "element alias 0\nproperty int8 a\nproperty uint8 b\nproperty int16 c\nproperty uint16 d\n"
      "property int32 e\nproperty uint32 f\nproperty float32 g\nproperty float64 h\n");
  const ply::Header header = ParseHeader(text, kFile);
  EXPECT_EQ(header.format, Format::kBinaryLittleEndian);
  ASSERT_EQ(header.elements.size(), 2u);
  ASSERT_EQ(header.comments.size(), 2u);
  EXPECT_EQ(header.comments[0], "made by hand");
  EXPECT_EQ(header.data_offset, text.size());
  for (const Element& element : header.elements) {
    EXPECT_EQ(element.stride, 1u + 1 + 2 + 2 + 4 + 4 + 4 + 8);
    const std::size_t offsets[] = {0, 1, 2, 4, 6, 10, 14, 18};
    const ScalarType types[] = {ScalarType::kInt8,    ScalarType::kUint8,  ScalarType::kInt16,
                                ScalarType::kUint16,  ScalarType::kInt32,  ScalarType::kUint32,
                                ScalarType::kFloat32, ScalarType::kFloat64};
    ASSERT_EQ(element.properties.size(), 8u);
    for (int p = 0; p < 8; ++p) {
      EXPECT_EQ(element.properties[p].offset, offsets[p]) << element.name << " " << p;
      EXPECT_EQ(element.properties[p].type, types[p]) << element.name << " " << p;
    }
  }
  EXPECT_EQ(header.Find("vertex")->count, 2u);
  EXPECT_EQ(header.Find("alias")->Find("h")->offset, 18u);
  EXPECT_EQ(header.Find("nothing"), nullptr);
}

TEST(PlyHeaderTest, AcceptsCrLfLinesAndEveryFormat) {
  const std::string crlf =
      "ply\r\nformat ascii 1.0\r\nelement vertex 1\r\nproperty float x\r\nend_header\r\n";
  const ply::Header header = ParseHeader(crlf, kFile);
  EXPECT_EQ(header.format, Format::kAscii);
  EXPECT_EQ(header.data_offset, crlf.size());
  EXPECT_EQ(ParseHeader(Header("", "binary_big_endian"), kFile).format, Format::kBinaryBigEndian);
}

TEST(PlyHeaderTest, RejectsMalformedHeadersNamingTheLine) {
  struct Case {
    std::string text;
    std::string expected;
  };
  const Case cases[] = {
      {"plx\nformat ascii 1.0\nend_header\n", "magic"},
      {"ply\nformat binary_middle_endian 1.0\nend_header\n",
       "unknown format \"binary_middle_endian\""},
      {"ply\nformat ascii 2.0\nend_header\n", "unsupported PLY version \"2.0\""},
      {Header("element vertex 1\nproperty float16 x\n"),
       "header line 4: unknown property type \"float16\""},
      {Header("property float x\n"), "\"property\" before any \"element\""},
      {Header("element vertex 1\nproperty float x\nproperty float x\n"),
       "duplicate property \"x\""},
      {Header("element a 1\nelement a 2\n"), "duplicate element \"a\""},
      {Header("element vertex many\n"), "count \"many\" is not a non-negative integer"},
      {Header("element vertex -3\n"), "count \"-3\""},
      {Header("element vertex 2147483649\n"), "count 2147483649 is absurd"},
      {Header("element vertex 1 2\n"), "expected \"element <name> <count>\""},
      {Header("elephant 1\n"), "unknown header keyword \"elephant\""},
      {"ply\nelement vertex 1\nformat ascii 1.0\nend_header\n",
       "\"element\" before the \"format\" line"},
      {"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n", "no \"end_header\""},
      {"ply\nend_header\n", "no \"format\" line"},
  };
  for (const Case& c : cases) {
    EXPECT_TRUE(FailsWith([&] { ParseHeader(c.text, kFile); }, kFile, {c.expected})) << c.text;
  }
}

TEST(PlyBodyTest, LocatesBinaryElementsBackToBack) {
  std::string bytes =
      Header("element a 2\nproperty ushort v\nelement b 1\nproperty int w\n", "binary_big_endian");
  bytes += std::string("\x01\x02\x03\x04", 4);  // a: 0x0102, 0x0304
  bytes += std::string("\xff\xff\xff\xfe", 4);  // b: -2
  const ply::Header header = ParseHeader(bytes, kFile);
  const Body body(header, bytes, kFile);
  const ElementData& a = *body.Find("a");
  const ElementData& b = *body.Find("b");
  EXPECT_EQ(ReadProperty<std::uint32_t>(a, 0, a.element->properties[0]), 0x0102u);
  EXPECT_EQ(ReadProperty<double>(a, 1, a.element->properties[0]), 0x0304);
  EXPECT_EQ(ReadProperty<float>(b, 0, b.element->properties[0]), -2.0f);
  EXPECT_EQ(body.Find("c"), nullptr);
}

TEST(PlyBodyTest, RejectsCountsThatDisagreeWithTheFileSize) {
  const std::string header = Header("element vertex 3\nproperty float x\nproperty float y\n");
  const std::string short_file = header + std::string(20, '\0');
  EXPECT_TRUE(FailsWith([&] { Body(ParseHeader(short_file, kFile), short_file, kFile); }, kFile,
                        {"element vertex", "3 records of 8 bytes", "only 20 bytes remain"}));
  const std::string long_file = header + std::string(28, '\0');
  EXPECT_TRUE(FailsWith([&] { Body(ParseHeader(long_file, kFile), long_file, kFile); }, kFile,
                        {"4 bytes follow the last element"}));
}

TEST(PlyBodyTest, RejectsListProperties) {
  const std::string bytes = Header("element face 0\nproperty list uchar int vertex_indices\n");
  EXPECT_TRUE(
      FailsWith([&] { Body(ParseHeader(bytes, kFile), bytes, kFile); }, kFile,
                {"element face property vertex_indices", "list properties are not supported"}));
}

TEST(PlyBodyTest, ConvertsAsciiRecords) {
  const std::string bytes =
      Header("element v 2\nproperty uchar a\nproperty float b\nproperty int c\n", "ascii") +
      "255 1.5 -7\n  0 -2e3\t 12\n\n";
  const ply::Header header = ParseHeader(bytes, kFile);
  const Body body(header, bytes, kFile);
  const ElementData& v = *body.Find("v");
  const auto& props = v.element->properties;
  EXPECT_EQ(ReadProperty<std::uint32_t>(v, 0, props[0]), 255u);
  EXPECT_EQ(ReadProperty<float>(v, 0, props[1]), 1.5f);
  EXPECT_EQ(ReadProperty<double>(v, 0, props[2]), -7.0);
  EXPECT_EQ(ReadProperty<float>(v, 1, props[1]), -2000.0f);
  EXPECT_EQ(ReadProperty<double>(v, 1, props[2]), 12.0);
}

TEST(PlyBodyTest, RejectsBadAsciiValues) {
  const std::string header = Header("element v 2\nproperty uchar a\nproperty float b\n", "ascii");
  struct Case {
    std::string data;
    std::vector<std::string_view> expected;
  };
  const Case cases[] = {
      {"300 1\n1 1\n", {"element v property a", "\"300\" at record 0 is not a valid uchar"}},
      {"1 1\n1 x1\n", {"element v property b", "\"x1\" at record 1 is not a valid float"}},
      {"1 1\n1\n", {"element v property b", "file ends at record 1 of 2"}},
      {"1 1\n1 1\n7\n", {"values follow the last element"}},
  };
  for (const Case& c : cases) {
    const std::string bytes = header + c.data;
    const ply::Header parsed = ParseHeader(bytes, kFile);
    EXPECT_TRUE(FailsWith([&] { Body(parsed, bytes, kFile); }, kFile, c.expected)) << c.data;
  }
}

TEST(PlyBodyTest, BoundsAsciiAllocationsByTheFileSize) {
  const std::string bytes = Header("element v 2000000000\nproperty float a\n", "ascii") + "1\n";
  EXPECT_TRUE(FailsWith([&] { Body(ParseHeader(bytes, kFile), bytes, kFile); }, kFile,
                        {"element v", "too short"}));
}

}  // namespace
}  // namespace ugs::ply
