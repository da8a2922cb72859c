// cfg_args: the Namespace(...) repr parser on the committed fixtures and on
// edge cases, and the config extraction's errors. cfg_args.h is internal to
// ugs_formats_scaffold and included by path.
#include "../../../formats/src/cfg_args.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "formats/scaffold/scaffold_test_util.h"

namespace ugs::cfg_args {
namespace {

using Kind = Literal::Kind;
using scaffold_test::FailsWith;

const std::string kFile = "model/cfg_args";

// Every key the reference's ModelParams writes, with its defaults, plus the
// fields to override.
std::string Namespace(const std::string& fields) {
  return "Namespace(sh_degree=3, " + fields +
         ", update_depth=3, update_init_factor=16, update_hierachy_factor=4, source_path='/data/x', "
         "model_path='out/x', images='images', resolution=-1, white_background=False, data_device='cuda', "
         "eval=True, lod=0, lowpoly=False, ds=1, ratio=1, undistorted=False)";
}

const std::string kDefaults =
    "feat_dim=32, n_offsets=10, voxel_size=0.001, use_feat_bank=False, appearance_dim=32, "
    "add_opacity_dist=False, add_cov_dist=False, add_color_dist=False";

const Literal& Find(const std::vector<std::pair<std::string, Literal>>& args, const std::string& key) {
  for (const auto& [name, value] : args)
    if (name == key) return value;
  ADD_FAILURE() << key << " not parsed";
  static const Literal none;
  return none;
}

TEST(CfgArgsTest, ReadsEveryFixture) {
  const ScaffoldGsConfig d = ReadCfgArgs(scaffold_test::FixturePath("default/cfg_args"));
  EXPECT_EQ(d.feat_dim, 32);
  EXPECT_EQ(d.n_offsets, 10);
  EXPECT_EQ(d.voxel_size, 0.01);
  EXPECT_EQ(d.appearance_dim, 0);
  EXPECT_FALSE(d.use_feat_bank || d.add_opacity_dist || d.add_cov_dist || d.add_color_dist);
  const ScaffoldGsConfig f = ReadCfgArgs(scaffold_test::FixturePath("full/cfg_args"));
  EXPECT_EQ(f.feat_dim, 16);
  EXPECT_EQ(f.n_offsets, 5);
  EXPECT_EQ(f.voxel_size, 0.005);
  EXPECT_EQ(f.appearance_dim, 8);
  EXPECT_TRUE(f.use_feat_bank && f.add_opacity_dist && f.add_cov_dist && f.add_color_dist);
  EXPECT_EQ(ReadCfgArgs(scaffold_test::FixturePath("unite/cfg_args")), d);
}

TEST(CfgArgsTest, ParsesTheWholeFixtureNamespace) {
  const auto args = ParseNamespace(scaffold_test::ReadFile(scaffold_test::FixturePath("default/cfg_args")), kFile);
  ASSERT_EQ(args.size(), 24u);  // ModelParams' 24 fields, in order
  EXPECT_EQ(args.front().first, "sh_degree");
  EXPECT_EQ(args.back().first, "add_color_dist");
  EXPECT_EQ(Find(args, "source_path").text, "/data/scaffold_fixtures/default");
  EXPECT_EQ(Find(args, "resolution").integer, -1);
  EXPECT_EQ(Find(args, "eval").kind, Kind::kBool);
}

TEST(CfgArgsTest, StringsWithQuotesAndEscapes) {
  const auto args = ParseNamespace(
      R"(Namespace(a='it\'s', b="say 'hi'", c='tab\tnl\nback\\slash', d='\x41\u00e9\U0001F600\101', e='', )"
      R"(f='unknown \q escape', g=b'raw', h='a"b'))",
      kFile);
  EXPECT_EQ(Find(args, "a").text, "it's");
  EXPECT_EQ(Find(args, "b").text, "say 'hi'");
  EXPECT_EQ(Find(args, "c").text, "tab\tnl\nback\\slash");
  EXPECT_EQ(Find(args, "d").text, "A\xc3\xa9\xf0\x9f\x98\x80" "A");
  EXPECT_EQ(Find(args, "e").text, "");
  EXPECT_EQ(Find(args, "f").text, "unknown \\q escape");
  EXPECT_EQ(Find(args, "g").text, "raw");
  EXPECT_EQ(Find(args, "h").text, "a\"b");
}

TEST(CfgArgsTest, NumbersListsTuplesDictsSetsAndCalls) {
  const auto args = ParseNamespace(
      "Namespace(i=-12, f=1e-05, g=-0.5, h=3.0, inf=inf, ninf=-inf, nan=nan, big=123456789012345678901234567890, "
      "l=[7000, 30000], empty=[], t=(1, 'a'), one=(5,), unit=(), d={'k': [1, 2], 2: None}, ed={}, s={1, 2}, "
      "n=None, p=PosixPath('/data/x'), fn=<function f at 0x7f00>, **{'odd-key': True})",
      kFile);
  EXPECT_EQ(Find(args, "i").integer, -12);
  EXPECT_EQ(Find(args, "f").real, 1e-05);
  EXPECT_EQ(Find(args, "g").real, -0.5);
  EXPECT_EQ(Find(args, "h").kind, Kind::kFloat);
  EXPECT_TRUE(std::isinf(Find(args, "inf").real) && Find(args, "inf").real > 0);
  EXPECT_TRUE(std::isinf(Find(args, "ninf").real) && Find(args, "ninf").real < 0);
  EXPECT_TRUE(std::isnan(Find(args, "nan").real));
  EXPECT_EQ(Find(args, "big").kind, Kind::kBigInt);
  ASSERT_EQ(Find(args, "l").items.size(), 2u);
  EXPECT_EQ(Find(args, "l").items[1].integer, 30000);
  EXPECT_TRUE(Find(args, "empty").items.empty());
  EXPECT_EQ(Find(args, "t").kind, Kind::kTuple);
  EXPECT_EQ(Find(args, "t").items[1].text, "a");
  EXPECT_EQ(Find(args, "one").kind, Kind::kTuple);
  EXPECT_EQ(Find(args, "unit").kind, Kind::kTuple);
  ASSERT_EQ(Find(args, "d").kind, Kind::kDict);
  EXPECT_EQ(Find(args, "d").items.size(), 4u);
  EXPECT_EQ(Find(args, "ed").kind, Kind::kDict);
  EXPECT_EQ(Find(args, "s").kind, Kind::kSet);
  EXPECT_EQ(Find(args, "n").kind, Kind::kNone);
  EXPECT_EQ(Find(args, "p").kind, Kind::kCall);
  EXPECT_EQ(Find(args, "p").items.at(0).text, "/data/x");
  EXPECT_EQ(Find(args, "fn").kind, Kind::kOpaque);
  EXPECT_TRUE(Find(args, "odd-key").boolean);
}

TEST(CfgArgsTest, WhitespaceAndTrailingComma) {
  const auto args = ParseNamespace("  Namespace( a = 1 ,\n b=[ 1 , 2 , ] , )\n", kFile);
  ASSERT_EQ(args.size(), 2u);
  EXPECT_EQ(Find(args, "b").items.size(), 2u);
  EXPECT_TRUE(ParseNamespace("Namespace()", kFile).empty());
}

TEST(CfgArgsTest, SyntaxErrorsNameTheOffset) {
  EXPECT_TRUE(FailsWith([] { ParseNamespace("Namespace(a=1", kFile); }, kFile, "text", {"at character 13"}));
  EXPECT_TRUE(FailsWith([] { ParseNamespace("Namspace(a=1)", kFile); }, kFile, "text", {"expected Namespace("}));
  EXPECT_TRUE(FailsWith([] { ParseNamespace("Namespace(a='abc)", kFile); }, kFile, "text", {"unterminated string"}));
  EXPECT_TRUE(FailsWith([] { ParseNamespace("Namespace(a=1) extra", kFile); }, kFile, "text", {"after Namespace"}));
  EXPECT_TRUE(FailsWith([] { ParseNamespace("Namespace(a=1e)", kFile); }, kFile, "text", {"bad number"}));
  EXPECT_TRUE(FailsWith([] { ParseNamespace("", kFile); }, kFile, "text"));
  EXPECT_TRUE(FailsWith([] { ParseNamespace("Namespace(a=1, a=2)", kFile); }, kFile, "a", {"twice"}));
  const std::string deep = "Namespace(a=" + std::string(1000, '[') + std::string(1000, ']') + ")";
  EXPECT_TRUE(FailsWith([&] { ParseNamespace(deep, kFile); }, kFile, "text", {"nesting deeper than 64"}));
}

ScaffoldGsConfig FromText(const std::string& text) { return ConfigFromNamespace(ParseNamespace(text, kFile), kFile); }

TEST(CfgArgsTest, ConfigFromTheReferenceDefaults) {
  const ScaffoldGsConfig c = FromText(Namespace(kDefaults));
  EXPECT_EQ(c.feat_dim, 32);
  EXPECT_EQ(c.appearance_dim, 32);
  EXPECT_EQ(c.voxel_size, 0.001);
  // An integer voxel size (e.g. --voxel_size 0 for the automatic choice) is a number too.
  EXPECT_EQ(FromText(Namespace("feat_dim=32, n_offsets=10, voxel_size=0, use_feat_bank=False, appearance_dim=0, "
                               "add_opacity_dist=False, add_cov_dist=False, add_color_dist=False"))
                .voxel_size,
            0.0);
}

TEST(CfgArgsTest, MissingKeyNamesIt) {
  for (const std::string key : {"feat_dim", "n_offsets", "voxel_size", "appearance_dim", "use_feat_bank",
                                "add_opacity_dist", "add_cov_dist", "add_color_dist"}) {
    std::string fields = kDefaults;
    const std::size_t at = fields.find(key + "=");
    const std::size_t end = fields.find(", ", at);
    fields.erase(at, end == std::string::npos ? std::string::npos : end + 2 - at);
    if (fields.ends_with(", ")) fields.resize(fields.size() - 2);
    EXPECT_TRUE(FailsWith([&] { FromText(Namespace(fields)); }, kFile, key, {"missing"})) << key;
  }
}

TEST(CfgArgsTest, WrongTypesAndRangesNameTheKey) {
  auto with = [](const std::string& from, const std::string& to) {
    std::string fields = kDefaults;
    fields.replace(fields.find(from), from.size(), to);
    return Namespace(fields);
  };
  EXPECT_TRUE(FailsWith([&] { FromText(with("feat_dim=32", "feat_dim='32'")); }, kFile, "feat_dim",
                        {"'32' (a string), expected an integer"}));
  EXPECT_TRUE(FailsWith([&] { FromText(with("feat_dim=32", "feat_dim=32.0")); }, kFile, "feat_dim", {"a float"}));
  EXPECT_TRUE(FailsWith([&] { FromText(with("feat_dim=32", "feat_dim=True")); }, kFile, "feat_dim", {"a bool"}));
  EXPECT_TRUE(FailsWith([&] { FromText(with("n_offsets=10", "n_offsets=0")); }, kFile, "n_offsets", {"1..1024"}));
  EXPECT_TRUE(FailsWith([&] { FromText(with("n_offsets=10", "n_offsets=99999999999999999999999")); }, kFile,
                        "n_offsets", {"beyond 64 bits"}));
  EXPECT_TRUE(FailsWith([&] { FromText(with("appearance_dim=32", "appearance_dim=-1")); }, kFile, "appearance_dim",
                        {"0..4096"}));
  EXPECT_TRUE(FailsWith([&] { FromText(with("use_feat_bank=False", "use_feat_bank=1")); }, kFile, "use_feat_bank",
                        {"expected True or False"}));
  EXPECT_TRUE(FailsWith([&] { FromText(with("add_cov_dist=False", "add_cov_dist=None")); }, kFile, "add_cov_dist",
                        {"None"}));
  EXPECT_TRUE(FailsWith([&] { FromText(with("voxel_size=0.001", "voxel_size='0.001'")); }, kFile, "voxel_size",
                        {"expected a finite number"}));
  EXPECT_TRUE(FailsWith([&] { FromText(with("voxel_size=0.001", "voxel_size=nan")); }, kFile, "voxel_size"));
  EXPECT_TRUE(FailsWith([&] { FromText(with("feat_dim=32, n_offsets=10, voxel_size=0.001, use_feat_bank=False",
                                            "feat_dim=30, n_offsets=10, voxel_size=0.001, use_feat_bank=True")); },
                        kFile, "feat_dim", {"multiple of 4"}));
}

TEST(CfgArgsTest, MissingFile) {
  scaffold_test::TempDir dir;
  EXPECT_TRUE(FailsWith([&] { ReadCfgArgs(dir.Path("cfg_args")); }, dir.Path("cfg_args"), "file", {"missing"}));
}

}  // namespace
}  // namespace ugs::cfg_args
