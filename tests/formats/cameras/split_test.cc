#include "ugs/formats/split.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <stdexcept>

#include "ugs/formats/error.h"

namespace ugs {
namespace {

namespace fs = std::filesystem;

class SplitTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("ugs_split_test_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
    for (int i = 0; i < 5; ++i) {
      PosedImage image;
      image.name = "images/" + std::to_string(i) + ".png";
      set_.images.push_back(image);
    }
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Write(const std::string& name, const std::string& text) {
    const fs::path path = dir_ / name;
    std::ofstream(path) << text;
    return path.string();
  }
  fs::path dir_;
  CameraSet set_;
};

TEST_F(SplitTest, SplitJsonAndEveryKth) {
  const TrainTestSplit split =
      ReadSplitJson(Write("split.json", R"({"train": ["images/0.png", "images/2.png"], "test": ["images/4.png"]})"),
                    set_);
  EXPECT_EQ(split.train, (std::vector<std::string>{"images/0.png", "images/2.png"}));
  EXPECT_EQ(split.test, (std::vector<std::string>{"images/4.png"}));
  const TrainTestSplit every = SplitEveryKth(set_, 2);
  EXPECT_EQ(every.test, (std::vector<std::string>{"images/1.png", "images/3.png"}));
  EXPECT_EQ(every.train.size(), 3u);
  EXPECT_EQ(SplitEveryKth(set_, 0).test.size(), 0u);
  EXPECT_THROW(SplitEveryKth(set_, 1), std::invalid_argument);
}

TEST_F(SplitTest, MalformedSplitFilesNameTheField) {
  const auto message = [&](const std::string& text) {
    try {
      ReadSplitJson(Write("bad.json", text), set_);
    } catch (const FormatError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message("{").find("json"), std::string::npos);
  EXPECT_NE(message(R"({"test": []})").find("train"), std::string::npos);
  EXPECT_NE(message(R"({"train": ["images/0.png", 3], "test": []})").find("train[1]"), std::string::npos);
  EXPECT_NE(message(R"({"train": ["images/7.png"], "test": []})").find("images/7.png"), std::string::npos);
  EXPECT_NE(message(R"({"train": ["images/0.png"], "test": ["images/0.png"]})").find("already listed"),
            std::string::npos);
  EXPECT_NE(message(R"({"train": [], "test": ["images/0.png"]})").find("no training images"), std::string::npos);
  EXPECT_THROW(ReadSplitJson((dir_ / "missing.json").string(), set_), FormatError);
}

TEST_F(SplitTest, SubsetKeepsTheOrderGivenAndRejectsUnknownNames) {
  const CameraSet subset = SubsetOf(set_, {"images/3.png", "images/1.png"});
  ASSERT_EQ(subset.images.size(), 2u);
  EXPECT_EQ(subset.images[0].name, "images/3.png");
  EXPECT_EQ(subset.images[1].name, "images/1.png");
  try {
    SubsetOf(set_, {"images/9.png"});
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("images/9.png"), std::string::npos);
  }
}

}  // namespace
}  // namespace ugs
