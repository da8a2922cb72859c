// File metadata: the format version, the model kind and its shape, the
// provenance; for Scaffold-GS maps also the config and the MLP weights, as
// JSON text (a few thousand floats: readable with any OpenVDB tool, and
// exact, since every float32 prints and parses back to itself).
#include <nlohmann/json.hpp>

#include <cmath>
#include <limits>

#include "map_file_grids.h"

namespace ugs::map_internal {
namespace {

using Json = nlohmann::json;

constexpr char kVersionKey[] = "ugs_format_version";
constexpr char kModelKey[] = "ugs_model";                  // v2
constexpr char kHasUncertaintyKey[] = "ugs_has_uncertainty";  // v2
constexpr char kKeptFractionKey[] = "ugs_kept_fraction";      // v2
constexpr char kShDegreeKey[] = "ugs_sh_degree";
constexpr char kCountKey[] = "ugs_num_gaussians";
constexpr char kAnchorCountKey[] = "ugs_num_anchors";          // v2, Scaffold-GS
constexpr char kScaffoldConfigKey[] = "ugs_scaffold_config";   // v2, Scaffold-GS
constexpr char kScaffoldMlpsKey[] = "ugs_scaffold_mlps";       // v2, Scaffold-GS
constexpr char kNumViewsKey[] = "ugs_num_views";
constexpr char kLambdaKey[] = "ugs_lambda";

struct StringField {
  const char* key;
  std::string MapProvenance::*member;
};
constexpr StringField kStringFields[] = {
    {"ugs_source", &MapProvenance::source},
    {"ugs_source_format", &MapProvenance::source_format},
    {"ugs_cameras", &MapProvenance::cameras},
    {"ugs_parameter_set", &MapProvenance::parameter_set},
    {"ugs_output", &MapProvenance::output},
    {"ugs_uncertainty_definition", &MapProvenance::uncertainty_definition},
    {"ugs_created_by", &MapProvenance::created_by},
    {"ugs_created_at", &MapProvenance::created_at},
};

template <typename T>
T RequireMeta(const std::string& path, const vdb::MetaMap& meta, const std::string& key) {
  using MetaT = vdb::TypedMetadata<T>;
  const vdb::Metadata::ConstPtr value = meta[key];
  if (!value) throw FormatError(path, Quoted("metadata", key), "missing.");
  const auto* typed = dynamic_cast<const MetaT*>(value.get());
  if (!typed) {
    throw FormatError(path, Quoted("metadata", key),
                      "has type " + value->typeName() + ", expected " + MetaT::staticTypeName() + ".");
  }
  return typed->value();
}

std::size_t RequireCount(const std::string& path, const vdb::MetaMap& meta, const char* key) {
  const std::int64_t count = RequireMeta<std::int64_t>(path, meta, key);
  if (count < 0 || count > std::numeric_limits<std::int32_t>::max()) {
    throw FormatError(path, Quoted("metadata", key), std::to_string(count) + " is outside 0..2^31-1.");
  }
  return static_cast<std::size_t>(count);
}

// ---- Scaffold-GS config and MLPs as JSON

Json LayerJson(const LinearLayer& layer) {
  return {{"in", layer.in}, {"out", layer.out}, {"weight", layer.weight}, {"bias", layer.bias}};
}

Json MlpJson(const TwoLayerMlp& mlp) { return {{"0", LayerJson(mlp.hidden)}, {"2", LayerJson(mlp.output)}}; }

Json MlpsJson(const ScaffoldGsModel& m) {
  Json out = {{"opacity_mlp", MlpJson(m.opacity_mlp)}, {"cov_mlp", MlpJson(m.cov_mlp)}, {"color_mlp", MlpJson(m.color_mlp)}};
  if (m.config.use_feat_bank) out["feature_bank_mlp"] = MlpJson(m.feature_bank_mlp);
  if (m.config.appearance_dim > 0)
    out["appearance_embedding"] = {{"rows", m.num_appearance_embeddings}, {"weight", m.appearance_embedding}};
  return out;
}

// Reads JSON text from a string metadata key; every failure names the key
// and the JSON path.
class JsonReader {
 public:
  JsonReader(const std::string& path, const vdb::MetaMap& meta, const char* key) : path_(path), key_(key) {
    const std::string text = RequireMeta<std::string>(path, meta, key);
    try {
      json_ = Json::parse(text);
    } catch (const Json::exception& e) {
      Fail("", std::string("not valid JSON: ") + e.what());
    }
  }

  const Json& root() const { return json_; }

  const Json& At(const Json& object, const std::string& name, const std::string& where) const {
    if (!object.is_object() || !object.contains(name)) Fail(where, "missing \"" + name + "\".");
    return object.at(name);
  }
  int Int(const Json& object, const std::string& name, const std::string& where) const {
    const Json& v = At(object, name, where);
    if (!v.is_number_integer()) Fail(where + "/" + name, "not an integer.");
    return v.get<int>();
  }
  bool Bool(const Json& object, const std::string& name, const std::string& where) const {
    const Json& v = At(object, name, where);
    if (!v.is_boolean()) Fail(where + "/" + name, "not true or false.");
    return v.get<bool>();
  }
  double Number(const Json& object, const std::string& name, const std::string& where) const {
    const Json& v = At(object, name, where);
    if (!v.is_number()) Fail(where + "/" + name, "not a number.");
    return v.get<double>();
  }
  std::vector<float> Floats(const Json& object, const std::string& name, const std::string& where) const {
    const Json& v = At(object, name, where);
    if (!v.is_array()) Fail(where + "/" + name, "not an array.");
    std::vector<float> out;
    out.reserve(v.size());
    for (const Json& x : v) {
      if (!x.is_number()) Fail(where + "/" + name, "holds a value that is not a number.");
      out.push_back(static_cast<float>(x.get<double>()));
    }
    return out;
  }

  [[noreturn]] void Fail(const std::string& where, const std::string& message) const {
    throw FormatError(path_, Quoted("metadata", key_) + (where.empty() ? "" : " at " + where), message);
  }

 private:
  const std::string& path_;
  std::string key_;
  Json json_;
};

ScaffoldGsConfig ReadConfig(const std::string& path, const vdb::MetaMap& meta) {
  const JsonReader r(path, meta, kScaffoldConfigKey);
  const Json& j = r.root();
  ScaffoldGsConfig c;
  c.feat_dim = r.Int(j, "feat_dim", "");
  c.n_offsets = r.Int(j, "n_offsets", "");
  c.voxel_size = r.Number(j, "voxel_size", "");
  c.appearance_dim = r.Int(j, "appearance_dim", "");
  c.use_feat_bank = r.Bool(j, "use_feat_bank", "");
  c.add_opacity_dist = r.Bool(j, "add_opacity_dist", "");
  c.add_cov_dist = r.Bool(j, "add_cov_dist", "");
  c.add_color_dist = r.Bool(j, "add_color_dist", "");
  if (std::string e = c.Validate(); !e.empty()) r.Fail("", e);
  return c;
}

void ReadMlps(const std::string& path, const vdb::MetaMap& meta, ScaffoldGsModel* m) {
  const JsonReader r(path, meta, kScaffoldMlpsKey);
  const auto layer = [&](const Json& mlp, const char* index, const std::string& where) {
    const Json& j = r.At(mlp, index, where);
    const std::string at = where + "/" + index;
    LinearLayer l;
    l.in = r.Int(j, "in", at);
    l.out = r.Int(j, "out", at);
    l.weight = r.Floats(j, "weight", at);
    l.bias = r.Floats(j, "bias", at);
    return l;
  };
  const auto mlp = [&](const char* name) {
    const Json& j = r.At(r.root(), name, "");
    return TwoLayerMlp{layer(j, "0", name), layer(j, "2", name)};
  };
  m->opacity_mlp = mlp("opacity_mlp");
  m->cov_mlp = mlp("cov_mlp");
  m->color_mlp = mlp("color_mlp");
  if (m->config.use_feat_bank) m->feature_bank_mlp = mlp("feature_bank_mlp");
  if (m->config.appearance_dim > 0) {
    const Json& e = r.At(r.root(), "appearance_embedding", "");
    m->num_appearance_embeddings = r.Int(e, "rows", "appearance_embedding");
    m->appearance_embedding = r.Floats(e, "weight", "appearance_embedding");
  }
}

}  // namespace

vdb::MetaMap MapMetadata(const UncertaintyMap& map) {
  vdb::MetaMap meta;
  meta.insertMeta(kVersionKey, vdb::Int32Metadata(kMapFormatVersion));
  meta.insertMeta(kModelKey, vdb::StringMetadata(SplatModelKindName(KindOf(map.model))));
  meta.insertMeta(kHasUncertaintyKey, vdb::Int32Metadata(map.uncertainty.empty() ? 0 : 1));
  if (const auto* scaffold = std::get_if<ScaffoldGsModel>(&map.model)) {
    meta.insertMeta(kAnchorCountKey, vdb::Int64Metadata(static_cast<std::int64_t>(scaffold->num_anchors())));
    meta.insertMeta(kScaffoldConfigKey, vdb::StringMetadata(scaffold->config.ToJson()));
    meta.insertMeta(kScaffoldMlpsKey, vdb::StringMetadata(MlpsJson(*scaffold).dump()));
  } else {
    const GaussianCloud& cloud = std::get<GaussianCloud>(map.model);
    meta.insertMeta(kShDegreeKey, vdb::Int32Metadata(cloud.sh_degree));
    meta.insertMeta(kCountKey, vdb::Int64Metadata(static_cast<std::int64_t>(cloud.size())));
  }
  meta.insertMeta(kKeptFractionKey, vdb::DoubleMetadata(map.provenance.kept_fraction));
  meta.insertMeta(kNumViewsKey, vdb::Int32Metadata(map.provenance.num_views));
  meta.insertMeta(kLambdaKey, vdb::DoubleMetadata(map.provenance.lambda));
  for (const StringField& field : kStringFields) {
    meta.insertMeta(field.key, vdb::StringMetadata(map.provenance.*field.member));
  }
  if (!map.retrieval.empty()) meta.insertMeta(kRetrievalKey, vdb::StringMetadata(RetrievalMetadata(map.retrieval)));
  return meta;
}

// The version first: a newer file gets the version message, not a complaint
// about whatever it changed.
GridShape ReadMapMetadata(const std::string& path, const vdb::MetaMap& meta, int* version_out, UncertaintyMap* map) {
  if (!meta[kVersionKey]) {
    throw FormatError(path, Quoted("metadata", kVersionKey), "missing: an OpenVDB file but not a UGS map.");
  }
  const int version = RequireMeta<std::int32_t>(path, meta, kVersionKey);
  if (version < kOldestReadableMapFormatVersion || version > kMapFormatVersion) {
    throw FormatError(path, Quoted("metadata", kVersionKey),
                      "map format version " + std::to_string(version) + " is not supported; this build reads versions " +
                          std::to_string(kOldestReadableMapFormatVersion) + " to " + std::to_string(kMapFormatVersion) +
                          ".");
  }
  *version_out = version;
  GridShape shape;
  // Version 1: explicit Gaussians, always baked, no kept fraction.
  std::string kind = SplatModelKindName(SplatModelKind::kGaussians);
  if (version >= 2) {
    kind = RequireMeta<std::string>(path, meta, kModelKey);
    const int baked = RequireMeta<std::int32_t>(path, meta, kHasUncertaintyKey);
    if (baked != 0 && baked != 1) throw FormatError(path, Quoted("metadata", kHasUncertaintyKey), "is neither 0 nor 1.");
    shape.has_uncertainty = baked == 1;
    map->provenance.kept_fraction = RequireMeta<double>(path, meta, kKeptFractionKey);
  }
  if (kind == SplatModelKindName(SplatModelKind::kScaffoldGs)) {
    ScaffoldGsModel model;
    model.config = ReadConfig(path, meta);
    ReadMlps(path, meta, &model);
    // The MLPs against the config now (a model without anchors checks just
    // them), so that a mismatch names the MLP rather than some attribute.
    if (std::string e = model.Validate(); !e.empty()) throw FormatError(path, Quoted("metadata", kScaffoldMlpsKey), e);
    shape.scaffold = model.config;
    shape.num_points = RequireCount(path, meta, kAnchorCountKey);
    map->model = std::move(model);
  } else if (kind == SplatModelKindName(SplatModelKind::kGaussians)) {
    shape.sh_degree = RequireMeta<std::int32_t>(path, meta, kShDegreeKey);
    if (shape.sh_degree < 0 || shape.sh_degree > 3) {
      throw FormatError(path, Quoted("metadata", kShDegreeKey), std::to_string(shape.sh_degree) + " is outside 0..3.");
    }
    shape.num_points = RequireCount(path, meta, kCountKey);
    map->model = GaussianCloud{};
  } else {
    throw FormatError(path, Quoted("metadata", kModelKey),
                      "\"" + kind + "\" is not a model kind (gaussians or scaffold-gs).");
  }
  map->provenance.num_views = RequireMeta<std::int32_t>(path, meta, kNumViewsKey);
  map->provenance.lambda = RequireMeta<double>(path, meta, kLambdaKey);
  for (const StringField& field : kStringFields) {
    map->provenance.*field.member = RequireMeta<std::string>(path, meta, field.key);
  }
  // Optional in version 2 (a reader that predates it ignores it).
  if (meta[kRetrievalKey]) shape.retrieval = RequireMeta<std::string>(path, meta, kRetrievalKey);
  return shape;
}

}  // namespace ugs::map_internal
