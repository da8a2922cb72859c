#include "ugs/mapper/inspect.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>

#include "ugs/formats/camera_set.h"
#include "ugs/formats/map_file.h"
#include "ugs/formats/map_source.h"
#include "ugs/render/scaffold_decoder.h"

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

// Of 3 coordinates per point.
Json Bounds(const std::vector<float>& points) {
  const std::size_t n = points.size() / 3;
  if (n == 0) return nullptr;
  Json min = Json::array(), max = Json::array(), p1 = Json::array(), p99 = Json::array();
  for (int axis = 0; axis < 3; ++axis) {
    std::vector<double> coordinate(n);
    for (std::size_t i = 0; i < n; ++i) coordinate[i] = points[3 * i + axis];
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
  out["bounds"] = Bounds(cloud.means);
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

Json MlpShape(const TwoLayerMlp& mlp, const char* activation) {
  return Json{{"input", mlp.hidden.in}, {"hidden", mlp.hidden.out}, {"output", mlp.output.out},
              {"activation", activation}};
}

// The mean, min and max kept fraction over the views (decoded at each).
Json KeptFraction(const ScaffoldGsModel& model, const std::string& cameras_path) {
  const CameraSet cameras = ReadCameraSet(cameras_path);
  if (cameras.images.empty()) throw std::invalid_argument(cameras_path + ": the camera set has no views");
  ScaffoldDecoder decoder;
  GaussianCloud cloud;
  std::vector<uint32_t> elements;
  std::vector<double> fractions;
  for (const PosedImage& view : cameras.images) {
    ScaffoldDecodeSummary summary;
    decoder.Decode(model, view.camera.WithoutDistortion(), view.cam_from_world, ScaffoldDecodeOptions{}, &cloud,
                   &elements, &summary);
    const double candidates = double(summary.num_visible_anchors) * model.config.n_offsets;
    if (candidates > 0) fractions.push_back(double(summary.num_kept) / candidates);
  }
  if (fractions.empty()) return nullptr;
  double sum = 0;
  for (double f : fractions) sum += f;
  return Json{{"source", cameras_path},
              {"views", fractions.size()},
              {"mean", sum / double(fractions.size())},
              {"min", *std::min_element(fractions.begin(), fractions.end())},
              {"max", *std::max_element(fractions.begin(), fractions.end())}};
}

Json ScaffoldSummary(const ScaffoldGsModel& m, const MapProvenance& provenance, const InspectOptions& options) {
  const std::size_t n = m.num_anchors(), k = m.config.n_offsets;
  std::vector<double> offset_scale(n), neural_scale(n), offset_length(n * k);
  for (std::size_t a = 0; a < n; ++a) {
    const float* s = &m.scalings[6 * a];
    offset_scale[a] = std::exp(double(std::max({s[0], s[1], s[2]})));
    neural_scale[a] = std::exp(double(std::max({s[3], s[4], s[5]})));
    for (std::size_t j = 0; j < k; ++j) {
      double squared = 0;
      for (int c = 0; c < 3; ++c) {
        const double d = double(m.offsets[3 * (a * k + j) + c]) * std::exp(double(s[c]));
        squared += d * d;
      }
      offset_length[a * k + j] = std::sqrt(squared);
    }
  }
  const ScaffoldGsConfig& c = m.config;
  Json out = Json::object();
  out["anchors"] = n;
  out["offsets_per_anchor"] = k;
  out["neural_gaussians"] = m.num_neural_gaussians();
  out["config"] = Json::parse(c.ToJson());
  Json mlps = Json{{"opacity", MlpShape(m.opacity_mlp, "tanh")},
                   {"cov", MlpShape(m.cov_mlp, "none")},
                   {"color", MlpShape(m.color_mlp, "sigmoid")}};
  if (c.use_feat_bank) mlps["feature_bank"] = MlpShape(m.feature_bank_mlp, "softmax");
  out["mlps"] = mlps;
  out["bounds"] = Bounds(m.anchors);
  out["offset_scale"] = Distribution(std::move(offset_scale));
  out["neural_scale"] = Distribution(std::move(neural_scale));
  out["offset_length"] = Distribution(std::move(offset_length));
  out["appearance_embeddings"] = m.num_appearance_embeddings;
  if (!options.cameras_path.empty()) {
    out["kept_fraction"] = KeptFraction(m, options.cameras_path);
  } else if (provenance.kept_fraction >= 0) {
    out["kept_fraction"] = Json{{"source", provenance.cameras.empty() ? "bake" : provenance.cameras},
                                {"mean", provenance.kept_fraction}};
  } else {
    out["kept_fraction"] = nullptr;
  }
  return out;
}

// Bytes on disk: the file, or for a Scaffold-GS folder cfg_args and the
// iteration folder read.
std::uintmax_t SourceBytes(const std::string& path, const UncertaintyMap& map, const MapSource& source) {
  if (source.kind != MapSourceKind::kScaffoldCheckpoint) return std::filesystem::file_size(path);
  std::uintmax_t bytes = std::filesystem::file_size(std::filesystem::path(path) / "cfg_args");
  for (const auto& entry : std::filesystem::directory_iterator(map.provenance.source))
    if (entry.is_regular_file()) bytes += entry.file_size();
  return bytes;
}

void AddMapFileKeys(const UncertaintyMap& map, const UncertaintyField& field, Json& out) {
  out["format_version"] = kMapFormatVersion;
  out["uncertainty"] = FloatDistribution(map.uncertainty);
  out["uncertainty_histogram"] = DecadeHistogram(map.uncertainty);
  out["information"] = FloatDistribution(map.information);
  out["field"] = Json{{"voxel_size", field.voxel_size()}, {"active_voxels", field.active_voxels()},
                      {"background", field.background()}};
  const MapProvenance& p = map.provenance;
  out["provenance"] = Json{{"source", p.source},
                           {"source_format", p.source_format},
                           {"num_views", p.num_views},
                           {"cameras", p.cameras},
                           {"parameter_set", p.parameter_set},
                           {"output", p.output},
                           {"lambda", p.lambda},
                           {"uncertainty_definition", p.uncertainty_definition},
                           {"created_by", p.created_by},
                           {"created_at", p.created_at},
                           {"kept_fraction", p.kept_fraction >= 0 ? Json(p.kept_fraction) : Json(nullptr)}};
  const RetrievalIndex& r = map.retrieval;
  out["retrieval"] = r.empty() ? Json(nullptr)
                               : Json{{"recipe", r.recipe},
                                      {"source", r.source},
                                      {"views", r.views.size()},
                                      {"num_words", r.num_words},
                                      {"feature_dim", r.feature_dim},
                                      {"working_width", r.working_width},
                                      {"bytes", r.stored_bytes()}};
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

std::string InspectMap(const std::string& path, const InspectOptions& options) {
  MapSourceOptions source_options;
  source_options.scaffold_iteration = options.scaffold_iteration;
  MapSource source;
  UncertaintyMap map;
  UncertaintyField field;
  if (DetectMapSource(path) == MapSourceKind::kMapFile) {
    map = ReadMapFile(path, &field);  // with the field, in one read
    source.format = "ugs-map";
  } else {
    map = ReadMapSource(path, source_options, &source);
  }
  Json out = Json::object();
  out["file"] = path;
  out["format"] = source.format;
  out["model"] = SplatModelKindName(KindOf(map.model));
  if (const auto* scaffold = std::get_if<ScaffoldGsModel>(&map.model)) {
    if (source.kind == MapSourceKind::kScaffoldCheckpoint) out["iteration"] = source.scaffold_iteration;
    const Json summary = ScaffoldSummary(*scaffold, map.provenance, options);  // items() does not own it
    for (const auto& [key, value] : summary.items()) out[key] = value;
  } else {
    if (!options.cameras_path.empty())
      throw std::invalid_argument("--cameras measures a Scaffold-GS map's kept fraction; " + path +
                                  " holds explicit Gaussians");
    const Json summary = CloudSummary(std::get<GaussianCloud>(map.model));
    for (const auto& [key, value] : summary.items()) out[key] = value;
  }
  out["file_size_bytes"] = SourceBytes(path, map, source);
  out["memory_bytes"] = ByteSize(map.model) + (map.uncertainty.size() + map.information.size()) * sizeof(float);
  if (source.kind == MapSourceKind::kMapFile) AddMapFileKeys(map, field, out);
  return out.dump(2);
}

}  // namespace ugs
