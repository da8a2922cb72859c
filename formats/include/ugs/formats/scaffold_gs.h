// A Scaffold-GS model (Lu et al., CVPR 2024), the map the UGS-Loc and GS-CPR
// papers train: anchors on a voxel grid, each with k learnable offsets, a
// feature vector and six log-scales, and three small MLPs that decode, per
// view, each visible anchor's k neural Gaussians (opacity, covariance,
// colour) from its feature and the viewing direction. The values are the raw
// stored ones, as the reference code's point_cloud.ply and MLPs hold them
// (../shared/docs/scaffold-gs.md section 2 is the authority); decoding lives
// in the render library (ugs/render/scaffold_decoder.h).
#pragma once

#include <array>
#include <cstddef>
#include <string>
#include <vector>

namespace ugs {

// One nn.Linear: y = W x + b, W in PyTorch's [out, in] row-major layout.
struct LinearLayer {
  int in = 0;
  int out = 0;
  std::vector<float> weight;  // out * in: weight[o * in + i]
  std::vector<float> bias;    // out

  bool operator==(const LinearLayer&) const = default;
};

// nn.Sequential(Linear, ReLU, Linear): indices 0 and 2 of the reference's
// modules. The output activation depends on the MLP (ScaffoldGsModel).
struct TwoLayerMlp {
  LinearLayer hidden;  // Sequential index 0
  LinearLayer output;  // Sequential index 2

  bool empty() const { return hidden.weight.empty() && output.weight.empty(); }
  bool operator==(const TwoLayerMlp&) const = default;
};

// Caps on a config's widths (Validate): the reference trains F = 32, k = 10,
// A = 32; the caps keep every product of them (MLP sizes, k * F, 7 * k) far
// inside int and a hostile cfg_args or map metadata from sizing huge arrays.
inline constexpr int kMaxScaffoldFeatDim = 4096;
inline constexpr int kMaxScaffoldOffsets = 1024;
inline constexpr int kMaxScaffoldAppearanceDim = 4096;

// The model's shape and decoding switches (the reference's cfg_args).
struct ScaffoldGsConfig {
  int feat_dim = 32;       // F
  int n_offsets = 10;      // k: neural Gaussians per anchor
  double voxel_size = 0.001;  // anchor grid edge (training only; kept for provenance)
  int appearance_dim = 0;  // A: width of the per-camera appearance embedding (0: none)
  bool use_feat_bank = false;
  bool add_opacity_dist = false;  // append the anchor-camera distance to the MLPs' input
  bool add_cov_dist = false;
  bool add_color_dist = false;

  // Input widths of the MLPs: [feature, view direction (3), distance?, appearance?].
  int opacity_input_dim() const { return feat_dim + 3 + (add_opacity_dist ? 1 : 0); }
  int cov_input_dim() const { return feat_dim + 3 + (add_cov_dist ? 1 : 0); }
  int color_input_dim() const { return feat_dim + 3 + (add_color_dist ? 1 : 0) + appearance_dim; }

  // Empty when the shape is usable (F, k >= 1; F divisible by 4 with the
  // feature bank; A >= 0; voxel_size finite); else a sentence naming the field.
  std::string Validate() const;
  // One-line JSON object with the fields above, named as in cfg_args, in
  // this order (the map file's metadata and `ugs-map inspect` use it).
  std::string ToJson() const;
  bool operator==(const ScaffoldGsConfig&) const = default;
};

struct ScaffoldGsModel {
  ScaffoldGsConfig config;

  // Per anchor a (N = num_anchors()), k = config.n_offsets, F = config.feat_dim:
  std::vector<float> anchors;    // 3N: world position
  std::vector<float> offsets;    // 3Nk: offsets[(a * k + j) * 3 + c], in units of exp(scalings[6a + c])
  std::vector<float> features;   // NF: features[a * F + f]
  std::vector<float> scalings;   // 6N log-scales: [0:3] scale the offsets, [3:6] the neural Gaussians' base size
  std::vector<float> rotations;  // 4N quaternion (w x y z), not normalised: used by the visibility prefilter only
  std::vector<float> opacity_logits;  // N: stored by the reference, never used in decoding

  // Decoders (scaffold-gs.md section 2.3), output activations:
  TwoLayerMlp opacity_mlp;       // F+3(+1) -> F -> k, tanh; a neural Gaussian is kept where it is > 0
  TwoLayerMlp cov_mlp;           // F+3(+1) -> F -> 7k: per offset scale logits (3) and a quaternion (4)
  TwoLayerMlp color_mlp;         // F+3(+1)+A -> F -> 3k, sigmoid
  TwoLayerMlp feature_bank_mlp;  // use_feat_bank only: 4 -> F -> 3, softmax
  // appearance_dim > 0 only: one row per training camera (nn.Embedding).
  int num_appearance_embeddings = 0;
  std::vector<float> appearance_embedding;  // num_appearance_embeddings * A

  std::size_t num_anchors() const { return anchors.size() / 3; }
  // The elements of per-neural-Gaussian arrays (baked uncertainty, Fisher):
  // element a * k + j is anchor a's offset j.
  std::size_t num_neural_gaussians() const { return num_anchors() * static_cast<std::size_t>(config.n_offsets); }
  // Where the decoder places neural Gaussian e = a * k + j, in double:
  // anchor + offset_j * exp(scaling[0:3]) (the decoder's own float
  // arithmetic rounds the same expression).
  std::array<double, 3> NeuralGaussianCentre(std::size_t e) const;

  // Empty string when the config is valid, every array has the size the
  // anchor count and config imply, every MLP has the shapes the config implies
  // (the feature bank and the embedding present exactly when the config asks
  // for them) and every value is finite; otherwise a sentence naming the first
  // offending array or layer, index and value.
  std::string Validate() const;

  // Bytes held by the arrays and the MLP weights.
  std::size_t ByteSize() const;

  bool operator==(const ScaffoldGsModel&) const = default;
};

}  // namespace ugs
