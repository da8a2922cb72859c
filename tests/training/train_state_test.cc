#include "ugs/training/train_state.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "ugs/formats/error.h"

namespace ugs {
namespace {
namespace fs = std::filesystem;

class TrainStateTest : public ::testing::Test {
 protected:
  void SetUp() override {
    path_ = (fs::temp_directory_path() / ("ugs_train_state_" + std::to_string(::getpid()))).string();
  }
  void TearDown() override { fs::remove(path_); }
  static TrainState Example() {
    TrainState s;
    s.model = "scaffold";
    s.floats["adam.0.m"] = {1.5f, -2.0f};
    s.ints["sampler.stack"] = {3, 1, 4};
    s.doubles["run.elapsed"] = {12.25};
    return s;
  }
  std::string Bytes() {
    std::ifstream in(path_, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  }
  void Write(const std::string& bytes) { std::ofstream(path_, std::ios::binary) << bytes; }
  std::string Error() {
    try {
      ReadTrainState(path_);
    } catch (const FormatError& e) {
      return e.what();
    }
    return "no error";
  }
  std::string path_;
};

TEST_F(TrainStateTest, RoundTrips) {
  WriteTrainState(path_, Example());
  const TrainState s = ReadTrainState(path_);
  EXPECT_EQ(s.model, "scaffold");
  EXPECT_EQ(s.Floats("adam.0.m", 2), (std::vector<float>{1.5f, -2.0f}));
  EXPECT_EQ(s.Ints("sampler.stack"), (std::vector<int64_t>{3, 1, 4}));
  EXPECT_EQ(s.Double("run.elapsed"), 12.25);
  EXPECT_THROW(s.Floats("adam.0.m", 3), std::invalid_argument);
  EXPECT_THROW(s.Ints("missing"), std::invalid_argument);
}

TEST_F(TrainStateTest, MalformedFilesNameWhatIsWrong) {
  WriteTrainState(path_, Example());
  const std::string good = Bytes();
  Write("not a state file at all");
  EXPECT_NE(Error().find("magic"), std::string::npos);
  std::string version = good;
  version[8] = 7;
  Write(version);
  EXPECT_NE(Error().find("unknown version 7"), std::string::npos);
  for (std::size_t cut : {std::size_t{10}, good.size() / 2, good.size() - 3}) {
    Write(good.substr(0, cut));
    const std::string error = Error();  // a cut inside the values reads as a count that cannot fit
    EXPECT_TRUE(error.find("truncated") != std::string::npos || error.find("do not fit") != std::string::npos)
        << cut << ": " << error;
  }
  Write(good + "xx");
  EXPECT_NE(Error().find("bytes after"), std::string::npos);
  std::string huge = good;
  // The first entry ("model"): kind (1 byte) and name length (4) after the 16-byte header, then "model",
  // then its u64 count: make it absurd.
  const std::size_t count_at = 16 + 1 + 4 + 5;
  for (int b = 0; b < 8; ++b) huge[count_at + b] = '\x7f';
  Write(huge);
  EXPECT_NE(Error().find("do not fit"), std::string::npos) << Error();
  std::string kind = good;
  kind[16] = 9;
  Write(kind);
  EXPECT_NE(Error().find("unknown kind 9"), std::string::npos);
  TrainState other = Example();
  other.model = "nerf";
  WriteTrainState(path_, other);
  EXPECT_NE(Error().find("unknown trainer"), std::string::npos);
  fs::remove(path_);
  EXPECT_NE(Error().find("cannot open"), std::string::npos);
}

}  // namespace
}  // namespace ugs
