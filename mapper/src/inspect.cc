#include "ugs/mapper/inspect.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>

#include "ugs/formats/map_file.h"
#include "ugs/formats/splat_io.h"

namespace ugs {
namespace {

// ordered_json keeps the contract's key order in the output.
using Json = nlohmann::ordered_json;

std::string PercentileKey(double p) {
  std::string key = "p";
  key += std::to_string(int(p));  // (appending dodges a GCC 12 -Wrestrict false positive)
  return key;
}

// {"p1": ..., ..., "p99": ...} of values, or null when there are none.
Json Distribution(std::vector<double> values) {
  if (values.empty()) return nullptr;
  std::sort(values.begin(), values.end());
  Json out = Json::object();
  for (double p : kInspectPercentiles) out[PercentileKey(p)] = Percentile(values, p);
  return out;
}

Json Bounds(const GaussianCloud& cloud) {
  const std::size_t n = cloud.size();
  if (n == 0) return nullptr;
  Json min = Json::array(), max = Json::array(), p1 = Json::array(), p99 = Json::array();
  for (int axis = 0; axis < 3; ++axis) {
    std::vector<double> coordinate(n);
    for (std::size_t i = 0; i < n; ++i) coordinate[i] = cloud.means[3 * i + axis];
    std::sort(coordinate.begin(), coordinate.end());
    min.push_back(coordinate.front());
    max.push_back(coordinate.back());
    p1.push_back(Percentile(coordinate, 1));
    p99.push_back(Percentile(coordinate, 99));
  }
  return Json{{"min", min}, {"max", max}, {"p1", p1}, {"p99", p99}};
}

Json CloudSummary(const GaussianCloud& cloud) {
  const std::size_t n = cloud.size();
  std::vector<double> opacity(n), scale_max(n), scale_min(n);
  for (std::size_t i = 0; i < n; ++i) {
    opacity[i] = 1.0 / (1.0 + std::exp(-double(cloud.opacity_logits[i])));
    const float* log_scale = &cloud.log_scales[3 * i];
    const float largest = std::max({log_scale[0], log_scale[1], log_scale[2]});
    const float smallest = std::min({log_scale[0], log_scale[1], log_scale[2]});
    scale_max[i] = std::exp(double(largest));
    scale_min[i] = std::exp(double(smallest));
  }
  Json out = Json::object();
  out["count"] = n;
  out["sh_degree"] = cloud.sh_degree;
  out["bounds"] = Bounds(cloud);
  out["opacity"] = Distribution(std::move(opacity));
  out["scale_max"] = Distribution(std::move(scale_max));
  out["scale_min"] = Distribution(std::move(scale_min));
  return out;
}

// Counts of the uncertainty over decades: bin b holds values in
// [10^(lo + b), 10^(lo + b + 1)), lo = floor(log10(min)); zeros are counted
// apart. Baked variances span many decades, so linear bins would put almost
// every Gaussian into the first.
Json DecadeHistogram(const std::vector<float>& values) {
  std::size_t zeros = 0;
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (float v : values) {
    if (v <= 0.0f) {
      ++zeros;
      continue;
    }
    lo = std::min(lo, std::floor(std::log10(double(v))));
    hi = std::max(hi, std::floor(std::log10(double(v))));
  }
  Json edges = Json::array(), counts = Json::array();
  if (lo <= hi) {
    std::vector<std::size_t> bins(static_cast<std::size_t>(hi - lo) + 1, 0);
    for (float v : values)
      if (v > 0.0f) ++bins[static_cast<std::size_t>(std::floor(std::log10(double(v))) - lo)];
    for (std::size_t b = 0; b <= bins.size(); ++b) edges.push_back(std::pow(10.0, lo + double(b)));
    for (std::size_t count : bins) counts.push_back(count);
  }
  return Json{{"zeros", zeros}, {"edges", edges}, {"counts", counts}};
}

Json FloatDistribution(const std::vector<float>& values) {
  return Distribution(std::vector<double>(values.begin(), values.end()));
}

std::string InspectMapFile(const std::string& path) {
  UncertaintyField field;
  const UncertaintyMap map = ReadMapFile(path, &field);
  Json out = Json::object();
  out["file"] = path;
  out["format"] = "ugs-map";
  const Json summary = CloudSummary(map.gaussians);
  for (const auto& [key, value] : summary.items()) out[key] = value;
  out["file_size_bytes"] = std::filesystem::file_size(path);
  out["memory_bytes"] = map.gaussians.ByteSize() + (map.uncertainty.size() + map.information.size()) * sizeof(float);
  out["format_version"] = kMapFormatVersion;
  out["uncertainty"] = FloatDistribution(map.uncertainty);
  out["uncertainty_histogram"] = DecadeHistogram(map.uncertainty);
  out["information"] = FloatDistribution(map.information);
  out["field"] = Json{{"voxel_size", field.voxel_size()}, {"active_voxels", field.active_voxels()},
                      {"background", field.background()}};
  const MapProvenance& p = map.provenance;
  out["provenance"] = Json{{"source", p.source}, {"source_format", p.source_format}, {"num_views", p.num_views},
                           {"cameras", p.cameras}, {"parameter_set", p.parameter_set}, {"output", p.output},
                           {"lambda", p.lambda}, {"uncertainty_definition", p.uncertainty_definition},
                           {"created_by", p.created_by}, {"created_at", p.created_at}};
  return out.dump(2);
}

}  // namespace

double Percentile(std::vector<double> values, double p) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  if (!std::is_sorted(values.begin(), values.end())) std::sort(values.begin(), values.end());
  const double rank = (values.size() - 1) * std::clamp(p, 0.0, 100.0) / 100.0;
  const std::size_t below = static_cast<std::size_t>(std::floor(rank));
  const std::size_t above = std::min(below + 1, values.size() - 1);
  const double t = rank - below;
  return values[below] + t * (values[above] - values[below]);
}

std::string InspectGaussianCloud(const GaussianCloud& cloud) {
  Json out = CloudSummary(cloud);
  out["memory_bytes"] = cloud.ByteSize();
  return out.dump(2);
}

std::string InspectSplatFile(const std::string& path) {
  if (IsMapFile(path)) return InspectMapFile(path);
  SplatFormat format = SplatFormat::kInriaPly;
  const GaussianCloud cloud = ReadSplatFile(path, &format);
  Json out = Json::object();
  out["file"] = path;
  out["format"] = SplatFormatName(format);
  const Json summary = CloudSummary(cloud);
  for (const auto& [key, value] : summary.items()) out[key] = value;
  out["file_size_bytes"] = std::filesystem::file_size(path);
  out["memory_bytes"] = cloud.ByteSize();
  return out.dump(2);
}

}  // namespace ugs
