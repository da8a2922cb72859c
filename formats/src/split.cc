#include "ugs/formats/split.h"

#include <algorithm>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <stdexcept>

#include "ugs/formats/error.h"

namespace ugs {

TrainTestSplit ReadSplitJson(const std::string& path, const CameraSet& cameras) {
  std::ifstream in(path);
  if (!in) throw FormatError(path, "file", "cannot open");
  nlohmann::json json;
  try {
    json = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(path, "json", e.what());
  }
  if (!json.is_object()) throw FormatError(path, "json", "expected an object with \"train\" and \"test\" lists");
  std::set<std::string> known;
  for (const PosedImage& image : cameras.images) known.insert(image.name);
  TrainTestSplit split;
  std::map<std::string, std::string> seen;  // path -> list
  for (const char* list : {"train", "test"}) {
    if (!json.contains(list) || !json[list].is_array())
      throw FormatError(path, list, "missing, or not a list of image paths");
    std::vector<std::string>& out = std::string(list) == "train" ? split.train : split.test;
    for (std::size_t i = 0; i < json[list].size(); ++i) {
      const auto& entry = json[list][i];
      const std::string field = std::string(list) + "[" + std::to_string(i) + "]";
      if (!entry.is_string()) throw FormatError(path, field, "not a string: " + entry.dump());
      const std::string name = entry.get<std::string>();
      if (!known.count(name)) throw FormatError(path, field, name + " is not an image of the camera file");
      if (auto it = seen.find(name); it != seen.end())
        throw FormatError(path, field, name + " is already listed in \"" + it->second + "\"");
      seen[name] = list;
      out.push_back(name);
    }
  }
  if (split.train.empty()) throw FormatError(path, "train", "no training images");
  return split;
}

TrainTestSplit SplitEveryKth(const CameraSet& cameras, int k) {
  if (k < 0 || k == 1) throw std::invalid_argument("--test-every must be 0 (no held-out images) or >= 2, got " +
                                                   std::to_string(k));
  std::vector<std::string> names;
  for (const PosedImage& image : cameras.images) names.push_back(image.name);
  std::sort(names.begin(), names.end());
  TrainTestSplit split;
  for (std::size_t i = 0; i < names.size(); ++i)
    ((k > 0 && (i + 1) % std::size_t(k) == 0) ? split.test : split.train).push_back(names[i]);
  return split;
}

CameraSet SubsetOf(const CameraSet& cameras, const std::vector<std::string>& names) {
  std::map<std::string, const PosedImage*> by_name;
  for (const PosedImage& image : cameras.images) by_name[image.name] = &image;
  CameraSet subset = cameras;
  subset.images.clear();
  for (const std::string& name : names) {
    const auto it = by_name.find(name);
    if (it == by_name.end()) throw std::invalid_argument(name + " is not an image of the camera set");
    subset.images.push_back(*it->second);
  }
  return subset;
}

}  // namespace ugs
