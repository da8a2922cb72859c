// The Scaffold-GS decoder's backward pass against central finite
// differences: of a scalar loss of the decoded attributes (every parameter
// group, every config flavour), and end to end through the rasterizer (a
// weighted sum of the render). Then determinism, validation and Adam
// against a hand computation.
#include "render_support/scaffold_models.h"
#include "ugs/gradients/scaffold_backward.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "render_support/finite_difference.h"
#include "ugs/gradients/adam.h"
#include "ugs/gradients/rasterizer_backward.h"
#include "ugs/render/internal/scaffold_decode.h"
#include "ugs/render/rasterizer.h"

namespace ugs {
namespace {

using render_internal::ScaffoldViewActivations;
using testing::CentralDifference;
using testing::FdResult;
using testing::FdSample;

// ---------------------------------------------------------------------------
// Random models of every flavour.

struct Flavour {
  std::string name;
  bool feat_bank = false;
  bool opacity_dist = false, cov_dist = false, color_dist = false;
  int appearance_dim = 0;
  int appearance_index = -1;
  int feat_dim = 8;
  int n_offsets = 4;
};

const Flavour kFlavours[] = {
    {"plain"},
    {"feature_bank", true},
    {"dist_flags", false, true, true, true},
    {"opacity_dist_only", false, true, false, false},
    {"appearance_row", false, false, false, false, 3, 1},
    {"appearance_mean", false, false, false, false, 3, -1},
    {"everything", true, true, false, true, 2, 2, 12, 3},
};

PinholeCamera TestCamera() {
  PinholeCamera camera;
  camera.width = 72;  // not a tile multiple
  camera.height = 54;
  camera.fx = 70.0;
  camera.fy = 68.0;
  camera.cx = 35.3;
  camera.cy = 26.1;
  return camera;
}

Rigid3d TestPose() {
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.3, Eigen::Vector3d(0.3, 1.0, -0.2).normalized()));
  return Rigid3d(q, Eigen::Vector3d(0.2, -0.1, 0.5));
}

ScaffoldGsConfig ConfigOf(const Flavour& flavour) {
  ScaffoldGsConfig c;
  c.feat_dim = flavour.feat_dim;
  c.n_offsets = flavour.n_offsets;
  c.appearance_dim = flavour.appearance_dim;
  c.use_feat_bank = flavour.feat_bank;
  c.add_opacity_dist = flavour.opacity_dist;
  c.add_cov_dist = flavour.cov_dist;
  c.add_color_dist = flavour.color_dist;
  return c;
}

// Anchors in front of the camera (a tenth behind it or beyond the image, so
// the prefilter drops some), with small log-scales so that the neural
// Gaussians are a few pixels wide.
ScaffoldGsModel RandomModel(const Flavour& flavour, std::size_t num_anchors, uint64_t seed, double log_scale = -3.0) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::normal_distribution<double> normal(0.0, 1.0);
  ScaffoldGsModel model = test::SizedScaffoldModel(ConfigOf(flavour), num_anchors);
  const ScaffoldGsConfig& c = model.config;
  const std::size_t n = num_anchors, k = c.n_offsets, f = c.feat_dim;
  const PinholeCamera camera = TestCamera();
  const Rigid3d world_from_cam = TestPose().Inverse();
  for (std::size_t a = 0; a < n; ++a) {
    const bool outside = unit(rng) < 0.1;
    const double z = outside ? -1.0 + 0.8 * unit(rng) : 1.0 + 2.0 * unit(rng);
    const double u = (0.1 + 0.8 * unit(rng)) * camera.width, v = (0.1 + 0.8 * unit(rng)) * camera.height;
    const Eigen::Vector3d p = world_from_cam * Eigen::Vector3d((u - camera.cx) / camera.fx * z,
                                                               (v - camera.cy) / camera.fy * z, z);
    for (int i = 0; i < 3; ++i) model.anchors[3 * a + i] = static_cast<float>(p[i]);
    for (int i = 0; i < 6; ++i) model.scalings[6 * a + i] = static_cast<float>(log_scale + 0.3 * normal(rng));
    model.rotations[4 * a] = 1.0f;
    for (std::size_t i = 0; i < 3 * k; ++i) model.offsets[3 * k * a + i] = static_cast<float>(normal(rng));
    for (std::size_t i = 0; i < f; ++i) model.features[f * a + i] = static_cast<float>(normal(rng));
  }
  const int fd = c.feat_dim, kd = c.n_offsets;
  test::RandomTwoLayerMlp(rng, c.opacity_input_dim(), fd, kd, &model.opacity_mlp);
  test::RandomTwoLayerMlp(rng, c.cov_input_dim(), fd, 7 * kd, &model.cov_mlp);
  test::RandomTwoLayerMlp(rng, c.color_input_dim(), fd, 3 * kd, &model.color_mlp);
  if (c.use_feat_bank) test::RandomTwoLayerMlp(rng, 4, fd, 3, &model.feature_bank_mlp);
  if (c.appearance_dim > 0) {
    model.num_appearance_embeddings = 4;
    model.appearance_embedding.resize(4 * std::size_t(c.appearance_dim));
    for (float& e : model.appearance_embedding) e = static_cast<float>(normal(rng));
  }
  EXPECT_EQ(model.Validate(), "");
  return model;
}

struct Decoded {
  ScaffoldViewActivations act;
  GaussianCloud cloud;
  std::vector<uint32_t> elements;
};

Decoded Decode(const ScaffoldGsModel& model, const ScaffoldDecodeOptions& options) {
  Decoded d;
  render_internal::ScaffoldDecodeWorkspace workspace;
  render_internal::DecodeScaffoldView(model, TestCamera(), TestPose(), options, &workspace, &d.act, &d.cloud,
                                      &d.elements);
  return d;
}

// A hash of every discrete decision of the decode: the visible anchors, the
// kept mask and the ReLU patterns. Within one pattern the decoded values are
// smooth in the parameters.
uint32_t DecodePattern(const ScaffoldViewActivations& act) {
  uint32_t h = 2166136261u;
  const auto mix = [&](uint32_t x) { h = (h ^ x) * 16777619u; };
  for (uint32_t a : act.visible) mix(a);
  for (uint8_t kept : act.kept) mix(kept);
  for (float x : act.hidden_pre) mix(x > 0.0f);
  for (float x : act.bank_hidden_pre) mix(x > 0.0f);
  return h;
}

// The same per anchor (1 for an anchor the prefilter drops).
std::vector<uint32_t> AnchorPatterns(const ScaffoldViewActivations& act, std::size_t num_anchors) {
  std::vector<uint32_t> pattern(num_anchors, 1);
  const std::size_t k = act.n_offsets, f = act.feat_dim;
  for (std::size_t v = 0; v < act.num_visible(); ++v) {
    uint32_t h = 2166136261u;
    const auto mix = [&](uint32_t x) { h = (h ^ x) * 16777619u; };
    for (std::size_t j = 0; j < k; ++j) mix(act.kept[v * k + j]);
    for (std::size_t u = 0; u < 3 * f; ++u) mix(act.hidden_pre[v * 3 * f + u] > 0.0f);
    if (!act.bank_hidden_pre.empty())
      for (std::size_t u = 0; u < f; ++u) mix(act.bank_hidden_pre[v * f + u] > 0.0f);
    pattern[act.visible[v]] = h;
  }
  return pattern;
}

// ---------------------------------------------------------------------------
// A loss of the decoded attributes: per neural Gaussian element (a * k + j,
// so that weights follow the Gaussian whatever else is kept), linear and
// quadratic weights on its 14 raw values; plus a linear and quadratic term
// on every slot's opacity pre-activation, kept or not (the extra input).

constexpr int kValues = 14;  // mean 3, log-scale 3, rotation 4, opacity logit 1, SH DC 3

struct AttributeLoss {
  std::vector<double> linear, quadratic;  // per element, kValues each
  std::vector<double> slot_linear, slot_quadratic;  // per element: on opacity_pre

  AttributeLoss(std::size_t num_elements, uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> normal(0.0, 1.0);
    for (std::size_t e = 0; e < num_elements * kValues; ++e) {
      linear.push_back(normal(rng));
      quadratic.push_back(0.3 * normal(rng));
    }
    for (std::size_t e = 0; e < num_elements; ++e) {
      slot_linear.push_back(normal(rng));
      slot_quadratic.push_back(0.3 * normal(rng));
    }
  }

  static void Values(const GaussianCloud& cloud, std::size_t i, double* x) {
    for (int c = 0; c < 3; ++c) {
      x[c] = cloud.means[3 * i + c];
      x[3 + c] = cloud.log_scales[3 * i + c];
      x[11 + c] = cloud.sh[3 * i + c];
    }
    for (int c = 0; c < 4; ++c) x[6 + c] = cloud.rotations[4 * i + c];
    x[10] = cloud.opacity_logits[i];
  }

  std::size_t Element(const ScaffoldViewActivations& act, std::size_t slot) const {
    return std::size_t(act.visible[slot / act.n_offsets]) * act.n_offsets + slot % act.n_offsets;
  }

  // The loss split by anchor (the terms of its neural Gaussians and slots):
  // each anchor's share is smooth while its own decisions hold.
  std::vector<double> PerAnchor(const Decoded& d, std::size_t num_anchors) const {
    std::vector<double> sum(num_anchors, 0.0);
    const std::size_t k = d.act.n_offsets;
    for (std::size_t i = 0; i < d.cloud.size(); ++i) {
      double x[kValues];
      Values(d.cloud, i, x);
      const std::size_t e = d.elements[i];
      for (int c = 0; c < kValues; ++c)
        sum[e / k] += linear[e * kValues + c] * x[c] + 0.5 * quadratic[e * kValues + c] * x[c] * x[c];
    }
    for (std::size_t slot = 0; slot < d.act.opacity_pre.size(); ++slot) {
      const std::size_t e = Element(d.act, slot);
      const double z = d.act.opacity_pre[slot];
      sum[e / k] += slot_linear[e] * z + 0.5 * slot_quadratic[e] * z * z;
    }
    return sum;
  }

  // dL / d the cloud's raw values, and dL / d opacity_pre.
  void Gradients(const Decoded& d, GaussianGradients* g, std::vector<float>* opacity_pre) const {
    const std::size_t m = d.cloud.size();
    g->means.assign(3 * m, 0.f);
    g->log_scales.assign(3 * m, 0.f);
    g->rotations.assign(4 * m, 0.f);
    g->opacity_logits.assign(m, 0.f);
    g->sh.assign(3 * m, 0.f);
    for (std::size_t i = 0; i < m; ++i) {
      double x[kValues], dx[kValues];
      Values(d.cloud, i, x);
      const std::size_t e = d.elements[i];
      for (int c = 0; c < kValues; ++c) dx[c] = linear[e * kValues + c] + quadratic[e * kValues + c] * x[c];
      for (int c = 0; c < 3; ++c) {
        g->means[3 * i + c] = float(dx[c]);
        g->log_scales[3 * i + c] = float(dx[3 + c]);
        g->sh[3 * i + c] = float(dx[11 + c]);
      }
      for (int c = 0; c < 4; ++c) g->rotations[4 * i + c] = float(dx[6 + c]);
      g->opacity_logits[i] = float(dx[10]);
    }
    opacity_pre->resize(d.act.opacity_pre.size());
    for (std::size_t slot = 0; slot < opacity_pre->size(); ++slot) {
      const std::size_t e = Element(d.act, slot);
      (*opacity_pre)[slot] = float(slot_linear[e] + slot_quadratic[e] * d.act.opacity_pre[slot]);
    }
  }
};

// ---------------------------------------------------------------------------
// Parameter groups: where a value lives in the model and its gradient.

struct Group {
  std::string name;
  std::function<std::vector<float>&(ScaffoldGsModel&)> values;
  std::function<const std::vector<float>&(const ScaffoldGradients&)> gradients;
  // Only every `stride`-th entry from `first` belongs (e.g. scalings[0:3]).
  std::size_t stride = 1, width = 1, first = 0;
};

#define UGS_ARRAY_GROUP(name, member)                                                                         \
  Group {                                                                                                     \
    name, [](ScaffoldGsModel& m) -> std::vector<float>& { return m.member; },                                 \
        [](const ScaffoldGradients& g) -> const std::vector<float>& { return g.member; }                      \
  }

std::vector<Group> GroupsOf(const ScaffoldGsModel& model) {
  std::vector<Group> groups = {UGS_ARRAY_GROUP("offsets", offsets), UGS_ARRAY_GROUP("features", features)};
  Group near_half = UGS_ARRAY_GROUP("scalings[0:3]", scalings);
  near_half.stride = 6, near_half.width = 3;
  Group far_half = near_half;
  far_half.name = "scalings[3:6]", far_half.first = 3;
  groups.push_back(near_half);
  groups.push_back(far_half);
  groups.push_back(UGS_ARRAY_GROUP("opacity_mlp.0.weight", opacity_mlp.hidden.weight));
  groups.push_back(UGS_ARRAY_GROUP("opacity_mlp.0.bias", opacity_mlp.hidden.bias));
  groups.push_back(UGS_ARRAY_GROUP("opacity_mlp.2.weight", opacity_mlp.output.weight));
  groups.push_back(UGS_ARRAY_GROUP("opacity_mlp.2.bias", opacity_mlp.output.bias));
  groups.push_back(UGS_ARRAY_GROUP("cov_mlp.0.weight", cov_mlp.hidden.weight));
  groups.push_back(UGS_ARRAY_GROUP("cov_mlp.0.bias", cov_mlp.hidden.bias));
  groups.push_back(UGS_ARRAY_GROUP("cov_mlp.2.weight", cov_mlp.output.weight));
  groups.push_back(UGS_ARRAY_GROUP("cov_mlp.2.bias", cov_mlp.output.bias));
  groups.push_back(UGS_ARRAY_GROUP("color_mlp.0.weight", color_mlp.hidden.weight));
  groups.push_back(UGS_ARRAY_GROUP("color_mlp.0.bias", color_mlp.hidden.bias));
  groups.push_back(UGS_ARRAY_GROUP("color_mlp.2.weight", color_mlp.output.weight));
  groups.push_back(UGS_ARRAY_GROUP("color_mlp.2.bias", color_mlp.output.bias));
  if (model.config.use_feat_bank) {
    groups.push_back(UGS_ARRAY_GROUP("feature_bank_mlp.0.weight", feature_bank_mlp.hidden.weight));
    groups.push_back(UGS_ARRAY_GROUP("feature_bank_mlp.0.bias", feature_bank_mlp.hidden.bias));
    groups.push_back(UGS_ARRAY_GROUP("feature_bank_mlp.2.weight", feature_bank_mlp.output.weight));
    groups.push_back(UGS_ARRAY_GROUP("feature_bank_mlp.2.bias", feature_bank_mlp.output.bias));
  }
  if (model.config.appearance_dim > 0) groups.push_back(UGS_ARRAY_GROUP("appearance_embedding", appearance_embedding));
  return groups;
}

bool InGroup(const Group& group, std::size_t index) {
  return index % group.stride >= group.first && index % group.stride < group.first + group.width;
}

// Up to `count` random members of the group whose gradient is nonzero, and
// a few whose gradient is zero (they must stay zero under differences).
std::vector<std::size_t> PickEntries(const Group& group, const std::vector<float>& gradient, int count,
                                     std::mt19937_64& rng) {
  std::vector<std::size_t> nonzero, zero;
  for (std::size_t e = 0; e < gradient.size(); ++e) {
    if (!InGroup(group, e)) continue;
    (gradient[e] != 0.0f ? nonzero : zero).push_back(e);
  }
  std::shuffle(nonzero.begin(), nonzero.end(), rng);
  std::shuffle(zero.begin(), zero.end(), rng);
  nonzero.resize(std::min<std::size_t>(nonzero.size(), count));
  for (std::size_t e = 0; e < std::min<std::size_t>(zero.size(), 2); ++e) nonzero.push_back(zero[e]);
  return nonzero;
}

// The "pixels" of an attribute-level difference are the anchors: each
// anchor's share of the loss, with its decisions as its structure, so that
// each is differenced at the largest step where its own decisions hold
// (UnstablePixels::kRefine) and its float noise stays its own.
FdSample AttributeSample(const ScaffoldGsModel& model, const ScaffoldDecodeOptions& options,
                         const AttributeLoss& loss, double applied) {
  const Decoded d = Decode(model, options);
  return FdSample{loss.PerAnchor(d, model.num_anchors()), AnchorPatterns(d.act, model.num_anchors()), applied};
}

std::vector<double> Sum(const std::vector<double>& derivative, const std::vector<uint8_t>&) {
  double sum = 0;
  for (double d : derivative) sum += d;
  return {sum};
}

// Each anchor's derivative on its own: the steps' agreement is judged per
// anchor, not on a sum whose terms may cancel.
std::vector<double> PerAnchor(const std::vector<double>& derivative, const std::vector<uint8_t>&) {
  return derivative;
}

struct GroupStats {
  int compared = 0, zero = 0, unresolved = 0;
  double max_relative = 0;
};

// The smallest distance of the view's decisions from their thresholds: the
// opacity pre-activations from the tanh > 0 mask, the hidden units from the
// ReLU's kink.
double Margin(const ScaffoldViewActivations& act) {
  double margin = std::numeric_limits<double>::infinity();
  for (float z : act.opacity_pre) margin = std::min(margin, 10.0 * std::abs(z));  // |z| >= 0.01 at margin 0.1
  for (float x : act.hidden_pre) margin = std::min(margin, 100.0 * std::abs(x));
  for (float x : act.bank_hidden_pre) margin = std::min(margin, 100.0 * std::abs(x));
  return margin;
}

// A random model whose decode at the test view is away from discrete events
// (the first seed from `seed` on with margin >= 0.1), so that differences of
// the shared weights, which move every anchor, resolve at moderate steps.
ScaffoldGsModel ModelAwayFromEvents(const Flavour& flavour, std::size_t num_anchors, uint64_t seed,
                                    const ScaffoldDecodeOptions& options, double log_scale = -3.0) {
  for (uint64_t s = seed; s < seed + 500; ++s) {
    ScaffoldGsModel model = RandomModel(flavour, num_anchors, s, log_scale);
    if (Margin(Decode(model, options).act) >= 0.1) return model;
  }
  ADD_FAILURE() << "no model away from discrete events";
  return RandomModel(flavour, num_anchors, seed);
}

class AttributeGradients : public ::testing::TestWithParam<Flavour> {};

TEST_P(AttributeGradients, EveryGroupMatchesFiniteDifferences) {
  const Flavour& flavour = GetParam();
  ScaffoldDecodeOptions options;
  options.appearance_index = flavour.appearance_index;
  ScaffoldGsModel model = ModelAwayFromEvents(flavour, 24, 11 + flavour.feat_dim + 7 * flavour.appearance_dim, options);
  const Decoded base = Decode(model, options);
  ASSERT_GT(base.act.num_visible(), 12u);
  ASSERT_GT(base.cloud.size(), 12u);
  ASSERT_LT(base.cloud.size(), base.act.num_visible() * flavour.n_offsets);  // some slots masked

  const AttributeLoss loss(model.num_neural_gaussians(), 5);
  GaussianGradients cloud_gradients;
  std::vector<float> opacity_pre;
  loss.Gradients(base, &cloud_gradients, &opacity_pre);
  ScaffoldGradients grads;
  grads.Reset(model);
  ScaffoldBackwardOptions backward_options;
  backward_options.appearance_index = flavour.appearance_index;
  AccumulateScaffoldBackward(model, base.act, cloud_gradients, opacity_pre, backward_options, &grads);

  std::mt19937_64 rng(3);
  testing::FdOptions fd_options;
  fd_options.max_halvings = 10;
  // The decode is float: an anchor's difference resolves its derivative to
  // ~1e-4 (the rounding of the ~50 values it moves, over the step), so the
  // steps need only agree to 1e-3.
  fd_options.agreement = 1e-3;
  fd_options.unstable_pixels = testing::UnstablePixels::kRefine;
  for (const Group& group : GroupsOf(model)) {
    GroupStats stats;
    const std::vector<float>& gradient = group.gradients(grads);
    const std::vector<std::size_t> entries = PickEntries(group, gradient, 6, rng);
    const int nonzero = static_cast<int>(
        std::count_if(entries.begin(), entries.end(), [&](std::size_t e) { return gradient[e] != 0.0f; }));
    for (std::size_t e : entries) {
      std::vector<float>& values = group.values(model);
      const float original = values[e];
      fd_options.step = std::ldexp(1.0, -3) * std::max(1.0f, std::abs(original));
      const FdResult fd = CentralDifference(
          [&](double h) {
            values[e] = static_cast<float>(original + h);
            FdSample sample = AttributeSample(model, options, loss, double(values[e]) - original);
            values[e] = original;
            return sample;
          },
          PerAnchor, fd_options);
      const double a = gradient[e];
      if (fd.unchanged) {
        EXPECT_EQ(a, 0.0) << group.name << "[" << e << "] has no effect";
        ++stats.zero;
        continue;
      }
      if (!fd.valid) {
        ++stats.unresolved;
        continue;
      }
      // The sum of the anchors' derivatives, against a scale free of their
      // cancellation: the sum of their magnitudes.
      double f = 0, scale = 1e-6;
      for (double d : fd.checked) f += d, scale += std::abs(d);
      const double noise = testing::Norm(fd.noise), error = std::abs(a - f);
      EXPECT_LE(error, 2e-4 * scale + 4 * noise)
          << flavour.name << " " << group.name << "[" << e << "]: analytic " << a << ", difference " << f
          << ", step " << fd.step;
      stats.max_relative = std::max(stats.max_relative, error / scale);
      ++stats.compared;
    }
    // Most nonzero entries resolve (an anchor at a decision's edge can spoil one).
    EXPECT_GE(stats.compared, std::min(nonzero, 3)) << flavour.name << " " << group.name << ": " << stats.unresolved
                                                    << " unresolved";
    std::cout << "[fd] " << flavour.name << " " << group.name << ": " << stats.compared << " compared, max relative "
              << stats.max_relative << ", " << stats.zero << " without effect, " << stats.unresolved
              << " unresolved\n";
  }
}

INSTANTIATE_TEST_SUITE_P(Flavours, AttributeGradients, ::testing::ValuesIn(kFlavours),
                         [](const ::testing::TestParamInfo<Flavour>& info) { return info.param.name; });

// Masked slots (tanh <= 0) are not rendered: without the opacity_pre term,
// their offsets get nothing; invisible anchors get nothing at all.
TEST(ScaffoldBackward, MaskedSlotsAndInvisibleAnchorsGetNoGradient) {
  const ScaffoldGsModel model = RandomModel(kFlavours[0], 60, 21);
  const Decoded d = Decode(model, {});
  const AttributeLoss loss(model.num_neural_gaussians(), 9);
  GaussianGradients cloud_gradients;
  std::vector<float> opacity_pre;
  loss.Gradients(d, &cloud_gradients, &opacity_pre);
  ScaffoldGradients grads;
  grads.Reset(model);
  AccumulateScaffoldBackward(model, d.act, cloud_gradients, {}, {}, &grads);
  const std::size_t k = model.config.n_offsets, f = model.config.feat_dim;
  std::vector<uint8_t> visible(model.num_anchors(), 0), kept(model.num_neural_gaussians(), 0);
  for (uint32_t a : d.act.visible) visible[a] = 1;
  for (uint32_t e : d.elements) kept[e] = 1;
  ASSERT_LT(d.act.num_visible(), model.num_anchors());
  for (std::size_t a = 0; a < model.num_anchors(); ++a) {
    for (std::size_t j = 0; j < k; ++j)
      for (int c = 0; c < 3; ++c)
        EXPECT_EQ(grads.offsets[(a * k + j) * 3 + c] != 0.0f, bool(kept[a * k + j])) << a << " " << j;
    if (visible[a]) continue;
    for (std::size_t i = 0; i < f; ++i) EXPECT_EQ(grads.features[a * f + i], 0.0f);
    for (int c = 0; c < 6; ++c) EXPECT_EQ(grads.scalings[6 * a + c], 0.0f);
  }
}

TEST(ScaffoldBackward, AccumulatesAndIsIdenticalForAnyThreadCount) {
  Flavour flavour = kFlavours[6];
  const ScaffoldGsModel model = RandomModel(flavour, 700, 4);
  ScaffoldDecodeOptions options;
  options.appearance_index = flavour.appearance_index;
  const Decoded d = Decode(model, options);
  ASSERT_GT(d.act.num_visible(), 3 * render_internal::kScaffoldChunkAnchors);
  const AttributeLoss loss(model.num_neural_gaussians(), 2);
  GaussianGradients cloud_gradients;
  std::vector<float> opacity_pre;
  loss.Gradients(d, &cloud_gradients, &opacity_pre);
  ScaffoldBackwardOptions backward;
  backward.appearance_index = flavour.appearance_index;
  const auto run = [&](int threads, int times) {
    ScaffoldGradients grads;
    grads.Reset(model);
    backward.num_threads = threads;
    ScaffoldBackward pass;
    for (int t = 0; t < times; ++t) pass.Accumulate(model, d.act, cloud_gradients, opacity_pre, backward, &grads);
    return grads;
  };
  const ScaffoldGradients one = run(1, 1), three = run(3, 1), twice = run(2, 2);
  const auto same = [](const ScaffoldGradients& a, const ScaffoldGradients& b) {
    return a.offsets == b.offsets && a.features == b.features && a.scalings == b.scalings &&
           a.opacity_mlp == b.opacity_mlp && a.cov_mlp == b.cov_mlp && a.color_mlp == b.color_mlp &&
           a.feature_bank_mlp == b.feature_bank_mlp && a.appearance_embedding == b.appearance_embedding;
  };
  EXPECT_TRUE(same(one, three));
  EXPECT_EQ(one.offsets, three.offsets);
  EXPECT_EQ(one.features, three.features);
  EXPECT_EQ(one.scalings, three.scalings);
  EXPECT_EQ(one.opacity_mlp.hidden.weight, three.opacity_mlp.hidden.weight);
  EXPECT_EQ(one.opacity_mlp.output.weight, three.opacity_mlp.output.weight);
  EXPECT_EQ(one.cov_mlp.output.weight, three.cov_mlp.output.weight);
  EXPECT_EQ(one.feature_bank_mlp.hidden.weight, three.feature_bank_mlp.hidden.weight);
  EXPECT_EQ(one.appearance_embedding, three.appearance_embedding);
  // Rounding differs (a banked feature takes three additions per pass).
  for (std::size_t e = 0; e < one.features.size(); ++e)
    EXPECT_NEAR(twice.features[e], 2.0f * one.features[e], 1e-5f * (1.0f + std::abs(one.features[e])));
  for (std::size_t e = 0; e < one.color_mlp.output.weight.size(); ++e)
    EXPECT_EQ(twice.color_mlp.output.weight[e], one.color_mlp.output.weight[e] * 2.0f);
}

TEST(ScaffoldBackward, RejectsMismatchedInputs) {
  const ScaffoldGsModel model = RandomModel(kFlavours[4], 30, 8);
  ScaffoldDecodeOptions options;
  options.appearance_index = 1;
  const Decoded d = Decode(model, options);
  ASSERT_GT(d.cloud.size(), 0u);
  GaussianGradients g;
  g.means.assign(3 * d.cloud.size(), 1.0f);
  ScaffoldGradients grads;
  grads.Reset(model);
  ScaffoldBackwardOptions ok;
  ok.appearance_index = 1;
  EXPECT_NO_THROW(AccumulateScaffoldBackward(model, d.act, g, {}, ok, &grads));
  const auto expect_throw = [&](const std::function<void()>& f, const std::string& what) {
    try {
      f();
      ADD_FAILURE() << "no throw for " << what;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  GaussianGradients bad = g;
  bad.means.pop_back();
  expect_throw([&] { AccumulateScaffoldBackward(model, d.act, bad, {}, ok, &grads); }, "means");
  bad = g;
  bad.sh.assign(3 * d.cloud.size() + 1, 0.0f);
  expect_throw([&] { AccumulateScaffoldBackward(model, d.act, bad, {}, ok, &grads); }, "sh");
  const std::vector<float> short_pre(d.act.opacity_pre.size() - 1, 0.0f);
  expect_throw([&] { AccumulateScaffoldBackward(model, d.act, g, short_pre, ok, &grads); }, "opacity_pre");
  ScaffoldBackwardOptions bad_row = ok;
  bad_row.appearance_index = 4;
  expect_throw([&] { AccumulateScaffoldBackward(model, d.act, g, {}, bad_row, &grads); }, "appearance_index");
  ScaffoldGradients unshaped;
  expect_throw([&] { AccumulateScaffoldBackward(model, d.act, g, {}, ok, &unshaped); }, "grads");
  const ScaffoldGsModel other = RandomModel(kFlavours[6], 30, 8);
  ScaffoldGradients other_grads;
  other_grads.Reset(other);
  expect_throw([&] { AccumulateScaffoldBackward(other, d.act, g, {}, ok, &other_grads); }, "activations");
}

// ---------------------------------------------------------------------------
// End to end: L = sum(w * rgb) of Render(Decode(model)), through the
// rasterizer's backward pass and the decoder's, against differences of
// decode + render. Pixels where a step flips a rasterizer decision are
// dropped from both sides; a step that flips a decoder decision is refused.

struct RenderLoss {
  std::vector<float> weights;  // 3 W H
  explicit RenderLoss(const PinholeCamera& camera, uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<float> normal(0.f, 1.f);
    for (int y = 0; y < camera.height; ++y)
      for (int x = 0; x < camera.width; ++x)
        for (int c = 0; c < 3; ++c)
          weights.push_back(1.f + 1.2f * x / camera.width - 0.7f * y / camera.height + 0.4f * normal(rng));
  }
  std::vector<float> Masked(const std::vector<uint8_t>& stable) const {
    std::vector<float> w = weights;
    for (std::size_t p = 0; p < stable.size(); ++p)
      if (!stable[p]) w[3 * p] = w[3 * p + 1] = w[3 * p + 2] = 0.f;
    return w;
  }
};

TEST(ScaffoldBackward, EndToEndThroughTheRasterizer) {
  for (const Flavour& flavour : {kFlavours[0], kFlavours[1], kFlavours[5]}) {
    ScaffoldDecodeOptions decode;
    decode.appearance_index = flavour.appearance_index;
    ScaffoldGsModel model = ModelAwayFromEvents(flavour, 25, 17, decode, -2.6);
    const PinholeCamera camera = TestCamera();
    const Rigid3d pose = TestPose();
    RenderOptions render;
    render.near_plane = decode.near_plane;
    const RenderLoss loss(camera, 6);
    const Decoded base = Decode(model, decode);
    ASSERT_GT(base.cloud.size(), 10u);
    const auto analytic = [&](const std::vector<float>& weights) {
      const RenderBackwardResult r =
          RenderBackward(base.cloud, camera, pose, render, RenderOutputGradients{weights, {}, {}});
      ScaffoldGradients grads;
      grads.Reset(model);
      ScaffoldBackwardOptions options;
      options.appearance_index = flavour.appearance_index;
      AccumulateScaffoldBackward(model, base.act, r.gaussians, {}, options, &grads);
      return grads;
    };
    const ScaffoldGradients full = analytic(loss.weights);
    testing::FdOptions fd_options;
    fd_options.max_halvings = 10;
    fd_options.agreement = 5e-4;
    fd_options.unstable_pixels = testing::UnstablePixels::kDrop;
    std::mt19937_64 rng(12);
    int compared = 0;
    double max_relative = 0;
    for (const Group& group : GroupsOf(model)) {
      const bool wanted = group.name == "offsets" || group.name == "features" || group.name == "scalings[3:6]" ||
                          group.name == "color_mlp.2.weight" || group.name == "cov_mlp.0.weight" ||
                          group.name == "opacity_mlp.2.bias" || group.name == "feature_bank_mlp.0.weight" ||
                          group.name == "appearance_embedding";
      if (!wanted) continue;
      for (std::size_t e : PickEntries(group, group.gradients(full), 3, rng)) {
        std::vector<float>& values = group.values(model);
        const float original = values[e];
        fd_options.step = std::ldexp(1.0, -5) * std::max(1.0f, std::abs(original));
        const FdResult fd = CentralDifference(
            [&](double h) {
              values[e] = static_cast<float>(original + h);
              const Decoded d = Decode(model, decode);
              const RenderResult r = Render(d.cloud, camera, pose, render);
              FdSample s{std::vector<double>(r.alpha.size()),
                         testing::DecisionStructure(r, d.cloud, camera, pose, render),
                         double(values[e]) - original};
              const uint32_t pattern = DecodePattern(d.act);
              for (std::size_t p = 0; p < s.values.size(); ++p) {
                for (int c = 0; c < 3; ++c) s.values[p] += double(loss.weights[3 * p + c]) * r.rgb[3 * p + c];
                s.structure[p] += pattern;
              }
              values[e] = original;
              return s;
            },
            Sum, fd_options);
        if (fd.unchanged || !fd.valid) continue;
        const ScaffoldGradients masked = analytic(loss.Masked(fd.stable));
        const double a = group.gradients(masked)[e], f = fd.checked[0], noise = testing::Norm(fd.noise);
        const double error = std::abs(a - f), scale = std::max({std::abs(a), std::abs(f), 1e-2});
        EXPECT_LE(error, 1e-3 * scale + 4 * noise)
            << flavour.name << " " << group.name << "[" << e << "]: analytic " << a << ", difference " << f;
        max_relative = std::max(max_relative, error / scale);
        ++compared;
      }
    }
    EXPECT_GE(compared, 12) << flavour.name;
    std::cout << "[fd] end to end " << flavour.name << ": " << compared << " compared, max relative " << max_relative
              << "\n";
  }
}

// ---------------------------------------------------------------------------
// Adam: three steps by hand (double), with a zero gradient in the middle
// (dense: the entry still moves), against the optimizer.

TEST(Adam, MatchesAHandComputation) {
  AdamOptions options;
  options.beta1 = 0.8;
  options.beta2 = 0.99;
  options.eps = 1e-6;
  Adam adam(3, options);
  std::vector<float> params = {1.0f, -2.0f, 0.5f};
  const std::vector<std::vector<float>> grads = {{0.5f, -1.0f, 0.0f}, {0.0f, 2.0f, 0.25f}, {-0.3f, 0.1f, 4.0f}};
  const std::vector<double> lrs = {0.1, 0.05, 0.2};
  std::vector<double> p = {1.0, -2.0, 0.5}, m(3, 0.0), v(3, 0.0);
  for (int t = 1; t <= 3; ++t) {
    adam.Step(params, grads[t - 1], lrs[t - 1]);
    for (int i = 0; i < 3; ++i) {
      const double g = grads[t - 1][i];
      m[i] = 0.8 * m[i] + 0.2 * g;
      v[i] = 0.99 * v[i] + 0.01 * g * g;
      const double m_hat = m[i] / (1 - std::pow(0.8, t));
      const double v_hat_sqrt = std::sqrt(v[i]) / std::sqrt(1 - std::pow(0.99, t));
      p[i] -= lrs[t - 1] * m_hat / (v_hat_sqrt + 1e-6);
      EXPECT_NEAR(params[i], p[i], 2e-6) << "step " << t << " entry " << i;
      EXPECT_NEAR(adam.first_moment()[i], m[i], 1e-6 * std::abs(m[i]) + 1e-12);
      EXPECT_NEAR(adam.second_moment()[i], v[i], 1e-6 * v[i] + 1e-12);
    }
  }
  EXPECT_EQ(adam.step_count(), 3);
  // The first step moves by ~lr * sign(g), whatever the gradient's scale.
  Adam fresh(1, AdamOptions{});
  std::vector<float> x = {0.0f};
  fresh.Step(x, std::vector<float>{1e-3f}, 0.01);
  EXPECT_NEAR(x[0], -0.01, 1e-6);
}

TEST(Adam, ResizeAndKeepRowsKeepTheStepCount) {
  Adam adam(4);
  std::vector<float> params(4, 0.0f);
  adam.Step(params, std::vector<float>{1, 2, 3, 4}, 0.1);
  const std::vector<float> m = adam.first_moment();
  adam.KeepRows({1, 0}, 2);  // rows of 2: keep the first
  ASSERT_EQ(adam.size(), 2u);
  EXPECT_EQ(adam.first_moment()[1], m[1]);
  adam.Resize(4);
  EXPECT_EQ(adam.first_moment()[3], 0.0f);
  EXPECT_EQ(adam.step_count(), 1);
  // A new row's first update uses the group's bias correction (t = 2).
  params.assign(4, 0.0f);
  adam.Step(params, std::vector<float>{0, 0, 0, 1}, 0.1);
  const double expected = 0.1 / (1 - 0.81) * 0.1 / (std::sqrt(0.001) / std::sqrt(1 - 0.998001) + 1e-8);
  EXPECT_NEAR(params[3], -expected, 1e-5);
  EXPECT_THROW(adam.Step(params, std::vector<float>(3, 0.0f), 0.1), std::invalid_argument);
  EXPECT_THROW(adam.Step(params, std::vector<float>(4, 0.0f), -1.0), std::invalid_argument);
  EXPECT_THROW(adam.KeepRows({1, 1, 1}, 2), std::invalid_argument);
  AdamOptions bad;
  bad.beta1 = 1.0;
  EXPECT_THROW(Adam(1, bad), std::invalid_argument);
}

// A rate per column equals separate Adams per column (3DGS's SH DC and rest groups).
TEST(Adam, PerColumnRatesEqualSeparateGroups) {
  const std::vector<double> rates = {0.1, 0.1, 0.004};
  Adam shared(6);
  std::vector<float> params = {1, 2, 3, 4, 5, 6};
  Adam first(4), second(2);
  std::vector<float> a = {1, 2, 4, 5}, b = {3, 6};
  for (int t = 0; t < 3; ++t) {
    const std::vector<float> g = {0.5f * t - 0.2f, 1.0f, -2.0f, 0.3f, 0.0f, 0.7f * t};
    shared.StepPerColumn(params, g, rates);
    first.Step(a, std::vector<float>{g[0], g[1], g[3], g[4]}, 0.1);
    second.Step(b, std::vector<float>{g[2], g[5]}, 0.004);
  }
  EXPECT_EQ(params, (std::vector<float>{a[0], a[1], b[0], a[2], a[3], b[1]}));
  EXPECT_THROW(shared.StepPerColumn(params, std::vector<float>(6, 0.0f), std::vector<double>(4, 0.1)),
               std::invalid_argument);
}

}  // namespace
}  // namespace ugs
