#include "ugs/formats/scaffold_gs.h"

#include <cmath>
#include <nlohmann/json.hpp>
#include <sstream>

#include "finite_values.h"

namespace ugs {
namespace {

using formats_internal::FirstNonFinite;

std::string CheckSize(const std::string& name, std::size_t size, std::size_t expected, const std::string& why) {
  if (size == expected) return {};
  return name + " holds " + std::to_string(size) + " values, expected " + std::to_string(expected) + " (" + why + ").";
}

std::string CheckLayer(const std::string& name, const LinearLayer& layer, int in, int out) {
  if (layer.in != in || layer.out != out) {
    return name + " is " + std::to_string(layer.out) + "x" + std::to_string(layer.in) + " (out x in), expected " +
           std::to_string(out) + "x" + std::to_string(in) + " for the config.";
  }
  if (std::string e = CheckSize(name + ".weight", layer.weight.size(), std::size_t(in) * out, "out x in");
      !e.empty())
    return e;
  if (std::string e = CheckSize(name + ".bias", layer.bias.size(), std::size_t(out), "out"); !e.empty()) return e;
  if (std::string e = FirstNonFinite(name + ".weight", layer.weight); !e.empty()) return e;
  return FirstNonFinite(name + ".bias", layer.bias);
}

std::string CheckMlp(const std::string& name, const TwoLayerMlp& mlp, int in, int hidden, int out) {
  if (std::string e = CheckLayer(name + ".0", mlp.hidden, in, hidden); !e.empty()) return e;
  return CheckLayer(name + ".2", mlp.output, hidden, out);
}

}  // namespace

std::string ScaffoldGsConfig::Validate() const {
  if (feat_dim < 1) return "feat_dim must be >= 1 (is " + std::to_string(feat_dim) + ").";
  if (n_offsets < 1) return "n_offsets must be >= 1 (is " + std::to_string(n_offsets) + ").";
  if (appearance_dim < 0) return "appearance_dim must be >= 0 (is " + std::to_string(appearance_dim) + ").";
  if (feat_dim > kMaxScaffoldFeatDim)
    return "feat_dim must be <= " + std::to_string(kMaxScaffoldFeatDim) + " (is " + std::to_string(feat_dim) + ").";
  if (n_offsets > kMaxScaffoldOffsets)
    return "n_offsets must be <= " + std::to_string(kMaxScaffoldOffsets) + " (is " + std::to_string(n_offsets) + ").";
  if (appearance_dim > kMaxScaffoldAppearanceDim)
    return "appearance_dim must be <= " + std::to_string(kMaxScaffoldAppearanceDim) + " (is " +
           std::to_string(appearance_dim) + ").";
  if (use_feat_bank && feat_dim % 4 != 0)
    return "feat_dim must be a multiple of 4 with use_feat_bank (is " + std::to_string(feat_dim) + ").";
  if (!std::isfinite(voxel_size)) return "voxel_size is not finite.";
  return {};
}

std::string ScaffoldGsConfig::ToJson() const {
  const nlohmann::ordered_json json = {{"feat_dim", feat_dim},
                                       {"n_offsets", n_offsets},
                                       {"voxel_size", voxel_size},
                                       {"appearance_dim", appearance_dim},
                                       {"use_feat_bank", use_feat_bank},
                                       {"add_opacity_dist", add_opacity_dist},
                                       {"add_cov_dist", add_cov_dist},
                                       {"add_color_dist", add_color_dist}};
  return json.dump();
}

std::string ScaffoldGsModel::Validate() const {
  if (std::string e = config.Validate(); !e.empty()) return "config: " + e;
  if (anchors.size() % 3 != 0)
    return "anchors holds " + std::to_string(anchors.size()) + " values, not a multiple of 3.";
  const std::size_t n = num_anchors(), k = config.n_offsets, f = config.feat_dim;
  const std::string per = std::to_string(n) + " anchors";
  if (std::string e = CheckSize("offsets", offsets.size(), 3 * n * k, per + " x n_offsets x 3"); !e.empty()) return e;
  if (std::string e = CheckSize("features", features.size(), n * f, per + " x feat_dim"); !e.empty()) return e;
  if (std::string e = CheckSize("scalings", scalings.size(), 6 * n, per + " x 6"); !e.empty()) return e;
  if (std::string e = CheckSize("rotations", rotations.size(), 4 * n, per + " x 4"); !e.empty()) return e;
  if (std::string e = CheckSize("opacity_logits", opacity_logits.size(), n, per); !e.empty()) return e;
  const int fd = config.feat_dim, kd = config.n_offsets;
  if (std::string e = CheckMlp("opacity_mlp", opacity_mlp, config.opacity_input_dim(), fd, kd); !e.empty()) return e;
  if (std::string e = CheckMlp("cov_mlp", cov_mlp, config.cov_input_dim(), fd, 7 * kd); !e.empty()) return e;
  if (std::string e = CheckMlp("color_mlp", color_mlp, config.color_input_dim(), fd, 3 * kd); !e.empty()) return e;
  if (config.use_feat_bank) {
    if (std::string e = CheckMlp("feature_bank_mlp", feature_bank_mlp, 4, fd, 3); !e.empty()) return e;
  } else if (!feature_bank_mlp.empty()) {
    return "feature_bank_mlp is present but the config has use_feat_bank False.";
  }
  if (config.appearance_dim > 0) {
    if (num_appearance_embeddings < 1)
      return "appearance_embedding is missing (appearance_dim is " + std::to_string(config.appearance_dim) + ").";
    if (std::string e = CheckSize("appearance_embedding", appearance_embedding.size(),
                                  std::size_t(num_appearance_embeddings) * config.appearance_dim,
                                  "num_appearance_embeddings x appearance_dim");
        !e.empty())
      return e;
  } else if (num_appearance_embeddings != 0 || !appearance_embedding.empty()) {
    return "appearance_embedding is present but the config has appearance_dim 0.";
  }
  const std::pair<const char*, const std::vector<float>*> arrays[] = {
      {"anchors", &anchors},   {"offsets", &offsets},     {"features", &features},
      {"scalings", &scalings}, {"rotations", &rotations}, {"opacity_logits", &opacity_logits},
      {"appearance_embedding", &appearance_embedding}};
  for (const auto& [name, values] : arrays)
    if (std::string e = FirstNonFinite(name, *values); !e.empty()) return e;
  return {};
}

std::array<double, 3> ScaffoldGsModel::NeuralGaussianCentre(std::size_t e) const {
  const std::size_t a = e / static_cast<std::size_t>(config.n_offsets);
  std::array<double, 3> x;
  for (int c = 0; c < 3; ++c)
    x[c] = double(anchors[3 * a + c]) + double(offsets[3 * e + c]) * std::exp(double(scalings[6 * a + c]));
  return x;
}

std::size_t ScaffoldGsModel::ByteSize() const {
  std::size_t floats = anchors.size() + offsets.size() + features.size() + scalings.size() + rotations.size() +
                       opacity_logits.size() + appearance_embedding.size();
  for (const TwoLayerMlp* mlp : {&opacity_mlp, &cov_mlp, &color_mlp, &feature_bank_mlp})
    floats += mlp->hidden.weight.size() + mlp->hidden.bias.size() + mlp->output.weight.size() + mlp->output.bias.size();
  return floats * sizeof(float);
}

}  // namespace ugs
