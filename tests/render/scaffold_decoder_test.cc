// The Scaffold-GS decoder against an independent slow reference written
// here from scaffold-gs.md section 3 (plain loops, double), the prefilter's
// edge cases, thread-count determinism, validation, and the TorchScript
// fixtures written by the reference code's own modules.
#include "render_support/scaffold_models.h"
#include "ugs/render/scaffold_decoder.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <iostream>
#include <filesystem>
#include <functional>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "ugs/formats/camera_set.h"
#include "ugs/formats/scaffold_checkpoint.h"
#include "ugs/render/internal/scaffold_decode.h"
#include "ugs/render/rasterizer.h"

namespace ugs {
namespace {

// ---------------------------------------------------------------------------
// Random models: PyTorch-default MLP initialisation, anchors spread in front
// of, behind and around the test camera.

struct Flavour {
  std::string name;
  bool feat_bank = false;
  bool opacity_dist = false, cov_dist = false, color_dist = false;
  int appearance_dim = 0;
  int appearance_index = -1;
  int feat_dim = 12;
  int n_offsets = 5;
};

PinholeCamera DecoderTestCamera() {
  PinholeCamera camera;
  camera.width = 150;  // not a multiple of the 16-pixel tile
  camera.height = 100;
  camera.fx = 140.0;
  camera.fy = 135.0;
  camera.cx = 70.3;  // off-centre principal point
  camera.cy = 53.9;
  return camera;
}

Rigid3d DecoderTestPose() {
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.4, Eigen::Vector3d(0.3, 1.0, -0.2).normalized()));
  return Rigid3d(q, Eigen::Vector3d(0.2, -0.1, 0.7));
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

ScaffoldGsModel RandomModel(const Flavour& flavour, std::size_t num_anchors, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::normal_distribution<double> normal(0.0, 1.0);
  ScaffoldGsModel model = test::SizedScaffoldModel(ConfigOf(flavour), num_anchors);
  const ScaffoldGsConfig& c = model.config;
  const std::size_t n = num_anchors, k = c.n_offsets, f = c.feat_dim;
  const PinholeCamera camera = DecoderTestCamera();
  const Rigid3d world_from_cam = DecoderTestPose().Inverse();
  for (std::size_t a = 0; a < n; ++a) {
    // Depths from behind the camera through the near plane to 6; pixel
    // positions well beyond the image so that the tile test decides some.
    const double z = unit(rng) < 0.1 ? -1.0 + 1.5 * unit(rng) : 0.1 + 6.0 * unit(rng);
    const double u = (unit(rng) * 2.0 - 0.5) * camera.width;
    const double v = (unit(rng) * 2.0 - 0.5) * camera.height;
    const Eigen::Vector3d p_cam((u - camera.cx) / camera.fx * z, (v - camera.cy) / camera.fy * z, z);
    const Eigen::Vector3d p = world_from_cam * p_cam;
    for (int i = 0; i < 3; ++i) model.anchors[3 * a + i] = static_cast<float>(p[i]);
    for (int i = 0; i < 6; ++i) model.scalings[6 * a + i] = static_cast<float>(-3.0 + 1.2 * normal(rng));
    for (int i = 0; i < 4; ++i) model.rotations[4 * a + i] = static_cast<float>(normal(rng));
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
  return model;
}

// ---------------------------------------------------------------------------
// The slow reference (double, plain loops), from scaffold-gs.md section 3.

struct RefVisibility {
  bool visible = false;
  bool borderline = false;  // a decisive quantity within rounding of its threshold
};

bool NearInteger(double x, double tolerance) { return std::abs(x - std::round(x)) < tolerance; }

RefVisibility RefPrefilterAnchor(const ScaffoldGsModel& model, std::size_t a, const PinholeCamera& camera,
                                 const Rigid3d& pose, double near) {
  RefVisibility out;
  const Eigen::Vector3d p(model.anchors[3 * a], model.anchors[3 * a + 1], model.anchors[3 * a + 2]);
  const Eigen::Vector3d pc = pose * p;
  out.borderline = std::abs(pc.z() - near) < 1e-5;
  if (!(pc.z() > near)) return out;
  const Eigen::Matrix3d r_view = pose.rotation.toRotationMatrix();
  Eigen::Quaterniond q(model.rotations[4 * a], model.rotations[4 * a + 1], model.rotations[4 * a + 2],
                       model.rotations[4 * a + 3]);
  q.normalize();
  Eigen::Vector3d scale;
  for (int c = 0; c < 3; ++c) scale[c] = std::exp(double(model.scalings[6 * a + c]));
  const Eigen::Matrix3d m = q.toRotationMatrix() * scale.asDiagonal();
  const Eigen::Matrix3d sigma = m * m.transpose();
  // INRIA's 1.3 tan(fov/2) clamp: the image edge plus 0.3 of the half field
  // of view on each side, measured from the principal point.
  const double half_x = 0.5 * camera.width / camera.fx, half_y = 0.5 * camera.height / camera.fy;
  const double lim_xn = (camera.cx + 0.5) / camera.fx + 0.3 * half_x;
  const double lim_xp = (camera.width - 0.5 - camera.cx) / camera.fx + 0.3 * half_x;
  const double lim_yn = (camera.cy + 0.5) / camera.fy + 0.3 * half_y;
  const double lim_yp = (camera.height - 0.5 - camera.cy) / camera.fy + 0.3 * half_y;
  const double z = pc.z();
  const double tx = std::clamp(pc.x() / z, -lim_xn, lim_xp) * z;
  const double ty = std::clamp(pc.y() / z, -lim_yn, lim_yp) * z;
  Eigen::Matrix<double, 2, 3> j;
  j << camera.fx / z, 0, -camera.fx * tx / (z * z), 0, camera.fy / z, -camera.fy * ty / (z * z);
  const Eigen::Matrix2d cov = j * r_view * sigma * r_view.transpose() * j.transpose() +
                              0.3 * Eigen::Matrix2d::Identity();
  const double det = cov.determinant();
  if (det == 0.0) return out;
  const double mid = 0.5 * (cov(0, 0) + cov(1, 1));
  const double lambda = mid + std::sqrt(std::max(0.1, mid * mid - det));
  const double three_sigma = 3.0 * std::sqrt(lambda);
  const double radius = std::ceil(three_sigma);
  if (NearInteger(three_sigma, 1e-4 * std::max(1.0, three_sigma))) out.borderline = true;
  const double centre[2] = {camera.fx * pc.x() / z + camera.cx, camera.fy * pc.y() / z + camera.cy};
  const int grid[2] = {(camera.width + 15) / 16, (camera.height + 15) / 16};
  bool nonempty = true;
  for (int axis = 0; axis < 2; ++axis) {
    const double lo_f = (centre[axis] - radius) / 16.0, hi_f = (centre[axis] + radius + 15.0) / 16.0;
    if (NearInteger(lo_f, 1e-4) || NearInteger(hi_f, 1e-4)) out.borderline = true;
    const auto clamp_tile = [&](double x) { return std::min<double>(grid[axis], std::max(0.0, std::trunc(x))); };
    if (clamp_tile(hi_f) - clamp_tile(lo_f) <= 0) nonempty = false;
  }
  out.visible = nonempty;
  return out;
}

std::vector<double> RefMlp(const TwoLayerMlp& mlp, const std::vector<double>& x, std::vector<double>* hidden_pre) {
  const LinearLayer& l0 = mlp.hidden;
  const LinearLayer& l1 = mlp.output;
  EXPECT_EQ(int(x.size()), l0.in);
  std::vector<double> h(l0.out);
  for (int o = 0; o < l0.out; ++o) {
    double sum = l0.bias[o];
    for (int i = 0; i < l0.in; ++i) sum += double(l0.weight[std::size_t(o) * l0.in + i]) * x[i];
    h[o] = sum;
  }
  if (hidden_pre) *hidden_pre = h;
  std::vector<double> y(l1.out);
  for (int o = 0; o < l1.out; ++o) {
    double sum = l1.bias[o];
    for (int i = 0; i < l1.in; ++i) sum += double(l1.weight[std::size_t(o) * l1.in + i]) * std::max(h[i], 0.0);
    y[o] = sum;
  }
  return y;
}

double RefSigmoid(double x) { return 1.0 / (1.0 + std::exp(-x)); }

// One neural Gaussian, activated as the reference rasterizes it.
struct RefGaussian {
  uint32_t element = 0;
  double opacity_pre = 0;  // before tanh: decides the mask
  double mean[3], scale[3], quat[4], opacity, rgb[3];
};

struct RefAnchor {
  std::vector<double> hidden_pre;  // opacity, cov, colour first layers stacked
  std::vector<RefGaussian> all;    // every offset, kept or not
};

RefAnchor RefDecodeAnchor(const ScaffoldGsModel& model, std::size_t a, const Eigen::Vector3d& centre,
                          int appearance_index) {
  const ScaffoldGsConfig& c = model.config;
  const int f = c.feat_dim, k = c.n_offsets;
  const Eigen::Vector3d p(model.anchors[3 * a], model.anchors[3 * a + 1], model.anchors[3 * a + 2]);
  const Eigen::Vector3d view = p - centre;
  const double dist = view.norm();
  const Eigen::Vector3d dir = view / dist;
  std::vector<double> feat(f);
  for (int i = 0; i < f; ++i) feat[i] = model.features[a * f + i];
  if (c.use_feat_bank) {
    const std::vector<double> logits = RefMlp(model.feature_bank_mlp, {dir[0], dir[1], dir[2], dist}, nullptr);
    const double top = std::max({logits[0], logits[1], logits[2]});
    double w[3], sum = 0;
    for (int i = 0; i < 3; ++i) sum += (w[i] = std::exp(logits[i] - top));
    for (double& wi : w) wi /= sum;
    // feat[:, ::4].repeat(4): the strided picks TILE over the channels.
    std::vector<double> mixed(f);
    for (int i = 0; i < f; ++i)
      mixed[i] = w[0] * model.features[a * f + 4 * (i % (f / 4))] + w[1] * model.features[a * f + 2 * (i % (f / 2))] +
                 w[2] * model.features[a * f + i];
    feat = mixed;
  }
  const auto input = [&](bool with_dist, bool with_appearance) {
    std::vector<double> x = feat;
    x.insert(x.end(), {dir[0], dir[1], dir[2]});
    if (with_dist) x.push_back(dist);
    if (with_appearance) {
      const int rows = model.num_appearance_embeddings;
      for (int e = 0; e < c.appearance_dim; ++e) {
        double value = 0;
        if (appearance_index >= 0) {
          value = model.appearance_embedding[std::size_t(appearance_index) * c.appearance_dim + e];
        } else {
          for (int r = 0; r < rows; ++r) value += model.appearance_embedding[std::size_t(r) * c.appearance_dim + e];
          value /= rows;
        }
        x.push_back(value);
      }
    }
    return x;
  };
  RefAnchor out;
  std::vector<double> h_op, h_cov, h_col;
  const std::vector<double> opacity = RefMlp(model.opacity_mlp, input(c.add_opacity_dist, false), &h_op);
  const std::vector<double> cov = RefMlp(model.cov_mlp, input(c.add_cov_dist, false), &h_cov);
  const std::vector<double> color = RefMlp(model.color_mlp, input(c.add_color_dist, c.appearance_dim > 0), &h_col);
  out.hidden_pre = h_op;
  out.hidden_pre.insert(out.hidden_pre.end(), h_cov.begin(), h_cov.end());
  out.hidden_pre.insert(out.hidden_pre.end(), h_col.begin(), h_col.end());
  for (int j = 0; j < k; ++j) {
    RefGaussian g;
    g.element = static_cast<uint32_t>(a * k + j);
    g.opacity_pre = opacity[j];
    g.opacity = std::tanh(opacity[j]);
    const double* r = &cov[7 * j];
    const double qn = std::sqrt(r[3] * r[3] + r[4] * r[4] + r[5] * r[5] + r[6] * r[6]);
    for (int i = 0; i < 4; ++i) g.quat[i] = r[3 + i] / qn;
    for (int i = 0; i < 3; ++i) {
      g.scale[i] = std::exp(double(model.scalings[6 * a + 3 + i])) * RefSigmoid(r[i]);
      g.mean[i] = p[i] + double(model.offsets[(a * k + j) * 3 + i]) * std::exp(double(model.scalings[6 * a + i]));
      g.rgb[i] = RefSigmoid(color[3 * j + i]);
    }
    out.all.push_back(g);
  }
  return out;
}

// The decoded cloud's Gaussian i, activated the same way.
RefGaussian Activated(const GaussianCloud& cloud, std::size_t i, uint32_t element) {
  RefGaussian g;
  g.element = element;
  double qn = 0;
  for (int c = 0; c < 4; ++c) qn += double(cloud.rotations[4 * i + c]) * cloud.rotations[4 * i + c];
  qn = std::sqrt(qn);
  for (int c = 0; c < 4; ++c) g.quat[c] = cloud.rotations[4 * i + c] / qn;
  for (int c = 0; c < 3; ++c) {
    g.mean[c] = cloud.means[3 * i + c];
    g.scale[c] = std::exp(double(cloud.log_scales[3 * i + c]));
    g.rgb[c] = 0.5 + kShC0 * cloud.sh[3 * i + c];
  }
  g.opacity = RefSigmoid(cloud.opacity_logits[i]);
  return g;
}

// |a - b| <= rel * max(|a|, |b|) + abs.
::testing::AssertionResult Close(const char* what, double got, double want, double rel, double abs) {
  if (std::abs(got - want) <= rel * std::max(std::abs(got), std::abs(want)) + abs)
    return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << what << ": got " << got << ", want " << want << " (diff "
                                       << got - want << ")";
}

void ExpectSameGaussian(const RefGaussian& got, const RefGaussian& want, double rel, double abs) {
  SCOPED_TRACE("element " + std::to_string(want.element));
  for (int c = 0; c < 3; ++c) {
    EXPECT_TRUE(Close("mean", got.mean[c], want.mean[c], rel, abs));
    EXPECT_TRUE(Close("scale", got.scale[c], want.scale[c], rel, 0.0));
    EXPECT_TRUE(Close("rgb", got.rgb[c], want.rgb[c], rel, abs));
  }
  // q and -q are the same rotation; the decoder keeps the MLP's sign.
  for (int c = 0; c < 4; ++c) EXPECT_TRUE(Close("quaternion", got.quat[c], want.quat[c], rel, abs));
  EXPECT_TRUE(Close("opacity", got.opacity, want.opacity, rel, abs));
}

// ---------------------------------------------------------------------------
// (a) Against the reference on every config flavour.

void PrintTo(const Flavour& flavour, std::ostream* os) { *os << flavour.name; }

class DecoderVsReference : public ::testing::TestWithParam<Flavour> {};

TEST_P(DecoderVsReference, MatchesOnRandomModels) {
  const Flavour flavour = GetParam();
  const PinholeCamera camera = DecoderTestCamera();
  const Rigid3d pose = DecoderTestPose();
  const Eigen::Vector3d centre = CameraCentreInWorld(pose);
  for (uint64_t seed = 1; seed <= 2; ++seed) {
    const ScaffoldGsModel model = RandomModel(flavour, 700, seed * 31 + flavour.feat_dim);
    ASSERT_EQ(model.Validate(), "");
    ScaffoldDecodeOptions options;
    options.near_plane = 0.2;
    options.appearance_index = flavour.appearance_index;

    // The prefilter: the same anchors except where the reference is within
    // rounding of a threshold.
    const std::vector<uint32_t> visible = PrefilterAnchors(model, camera, pose, options.near_plane);
    const std::set<uint32_t> visible_set(visible.begin(), visible.end());
    std::size_t ref_visible = 0, borderline = 0;
    std::vector<uint32_t> common;
    for (std::size_t a = 0; a < model.num_anchors(); ++a) {
      const RefVisibility ref = RefPrefilterAnchor(model, a, camera, pose, options.near_plane);
      ref_visible += ref.visible;
      const bool got = visible_set.count(static_cast<uint32_t>(a)) > 0;
      if (ref.borderline) {
        ++borderline;
      } else {
        EXPECT_EQ(got, ref.visible) << "anchor " << a;
      }
      if (got && ref.visible) common.push_back(static_cast<uint32_t>(a));
    }
    EXPECT_GT(ref_visible, model.num_anchors() / 10);
    EXPECT_LT(ref_visible, model.num_anchors() * 4 / 5);
    EXPECT_LT(borderline, model.num_anchors() / 50);

    GaussianCloud cloud;
    std::vector<uint32_t> elements;
    ScaffoldDecodeSummary summary;
    ScaffoldDecoder decoder;
    decoder.Decode(model, camera, pose, options, &cloud, &elements, &summary);
    ASSERT_EQ(cloud.Validate(), "");
    ASSERT_EQ(elements.size(), cloud.size());
    EXPECT_EQ(cloud.sh_degree, 0);
    EXPECT_EQ(summary.num_anchors, model.num_anchors());
    EXPECT_EQ(summary.num_visible_anchors, visible.size());
    EXPECT_EQ(summary.num_kept, cloud.size());
    EXPECT_GE(summary.total_ms, summary.prefilter_ms);
    std::map<uint32_t, std::size_t> decoded;  // element -> cloud index
    for (std::size_t i = 0; i < elements.size(); ++i) {
      if (i > 0) {
        EXPECT_LT(elements[i - 1], elements[i]) << "not ordered by anchor then offset";
      }
      decoded[elements[i]] = i;
      EXPECT_TRUE(visible_set.count(elements[i] / model.config.n_offsets)) << "element of an invisible anchor";
    }

    // The neural Gaussians of the anchors both call visible.
    std::size_t kept = 0, compared = 0;
    for (uint32_t a : common) {
      const RefAnchor ref = RefDecodeAnchor(model, a, centre, flavour.appearance_index);
      for (const RefGaussian& want : ref.all) {
        const bool ref_kept = want.opacity > 0;
        const auto it = decoded.find(want.element);
        if (std::abs(want.opacity_pre) < 1e-5) continue;  // the mask is decided by rounding
        ASSERT_EQ(it != decoded.end(), ref_kept) << "element " << want.element << " z " << want.opacity_pre;
        if (!ref_kept) continue;
        ++kept;
        ExpectSameGaussian(Activated(cloud, it->second, want.element), want, 2e-5, 2e-6);
        ++compared;
      }
    }
    EXPECT_GT(compared, 100u);
    EXPECT_GT(kept, 0u);
  }
}

INSTANTIATE_TEST_SUITE_P(
    Configs, DecoderVsReference,
    ::testing::Values(Flavour{"plain"}, Flavour{"feature_bank", true},
                      Flavour{"opacity_dist", false, true}, Flavour{"cov_and_color_dist", false, false, true, true},
                      Flavour{"bank_and_all_dists", true, true, true, true},
                      Flavour{"appearance_row", false, false, false, false, 6, 2},
                      Flavour{"appearance_mean_bank_color_dist", true, false, false, true, 6, -1},
                      Flavour{"defaults_f32_k10", false, false, false, false, 0, -1, 32, 10},
                      Flavour{"everything_f32_k10", true, true, false, true, 8, 1, 32, 10}),
    [](const ::testing::TestParamInfo<Flavour>& info) { return info.param.name; });

// The intermediates the gradient library reads agree with the reference and
// with the public decode.
TEST(ScaffoldDecoder, ActivationsMatchReferenceAndDecode) {
  const Flavour flavour{"act", true, true, false, true, 5, 3, 16, 6};
  const ScaffoldGsModel model = RandomModel(flavour, 500, 77);
  const PinholeCamera camera = DecoderTestCamera();
  const Rigid3d pose = DecoderTestPose();
  ScaffoldDecodeOptions options;
  options.appearance_index = flavour.appearance_index;
  render_internal::ScaffoldDecodeWorkspace workspace;
  render_internal::ScaffoldViewActivations act;
  GaussianCloud cloud;
  std::vector<uint32_t> elements;
  render_internal::DecodeScaffoldView(model, camera, pose, options, &workspace, &act, &cloud, &elements);

  GaussianCloud public_cloud;
  std::vector<uint32_t> public_elements;
  ScaffoldDecoder().Decode(model, camera, pose, options, &public_cloud, &public_elements);
  EXPECT_EQ(elements, public_elements);
  // Bit for bit, although the activations path writes its matrices at
  // other addresses (alignments) than the public path's scratch.
  EXPECT_EQ(cloud.means, public_cloud.means);
  EXPECT_EQ(cloud.log_scales, public_cloud.log_scales);
  EXPECT_EQ(cloud.rotations, public_cloud.rotations);
  EXPECT_EQ(cloud.opacity_logits, public_cloud.opacity_logits);
  EXPECT_EQ(cloud.sh, public_cloud.sh);
  EXPECT_EQ(act.visible, PrefilterAnchors(model, camera, pose, options.near_plane));

  const int f = model.config.feat_dim, k = model.config.n_offsets;
  const std::size_t nv = act.num_visible();
  ASSERT_GT(nv, 50u);
  ASSERT_EQ(act.input.size(), (f + 4) * nv);
  ASSERT_EQ(act.hidden_pre.size(), 3 * f * nv);
  ASSERT_EQ(act.bank_weights.size(), 3 * nv);
  ASSERT_EQ(act.kept.size(), k * nv);
  ASSERT_EQ(act.kept_slots.size(), cloud.size());
  const Eigen::Vector3d centre = CameraCentreInWorld(pose);
  for (std::size_t v = 0; v < nv; ++v) {
    const uint32_t a = act.visible[v];
    const RefAnchor ref = RefDecodeAnchor(model, a, centre, options.appearance_index);
    for (int r = 0; r < 3 * f; ++r)
      EXPECT_TRUE(Close("hidden_pre", act.hidden_pre[3 * f * v + r], ref.hidden_pre[r], 1e-5, 1e-5));
    const float* x = &act.input[(f + 4) * v];
    EXPECT_TRUE(Close("distance", x[f + 3], (Eigen::Vector3d(model.anchors[3 * a], model.anchors[3 * a + 1],
                                                             model.anchors[3 * a + 2]) - centre).norm(), 1e-5, 0));
    EXPECT_NEAR(act.bank_weights[3 * v] + act.bank_weights[3 * v + 1] + act.bank_weights[3 * v + 2], 1.0, 1e-6);
    for (int j = 0; j < k; ++j) {
      const float z = act.opacity_pre[k * v + j];
      EXPECT_TRUE(Close("opacity_pre", z, ref.all[j].opacity_pre, 1e-5, 1e-5));
      EXPECT_EQ(act.kept[k * v + j], z > 0 ? 1 : 0);
    }
  }
  for (std::size_t i = 0; i < act.kept_slots.size(); ++i) {
    const uint32_t slot = act.kept_slots[i];
    EXPECT_EQ(elements[i], act.visible[slot / k] * k + slot % k);
    EXPECT_EQ(act.kept[slot], 1);
  }
}

// ---------------------------------------------------------------------------
// (b) The prefilter's edge cases, on hand-placed tiny anchors (footprint
// radius 3: the 2D covariance is the 0.3 dilation alone) seen by an
// axis-aligned camera.

struct EdgeScene {
  PinholeCamera camera;
  ScaffoldGsModel model;
  std::vector<std::string> names;
};

// 70 x 50 pixels: 5 x 4 tiles, the grid reaching to 80 x 64.
EdgeScene MakeEdgeScene() {
  EdgeScene scene;
  scene.camera.width = 70;
  scene.camera.height = 50;
  scene.camera.fx = scene.camera.fy = 50.0;
  scene.camera.cx = 34.5;
  scene.camera.cy = 24.5;
  Flavour flavour;
  scene.model = RandomModel(flavour, 0, 3);
  return scene;
}

// An anchor at pixel (u, v), depth z (identity pose), with log-scale `log_scale`.
void AddAnchor(EdgeScene* scene, const std::string& name, double u, double v, float z, float log_scale = -12.0f) {
  ScaffoldGsModel& m = scene->model;
  const PinholeCamera& c = scene->camera;
  m.anchors.push_back(static_cast<float>((u - c.cx) / c.fx * z));
  m.anchors.push_back(static_cast<float>((v - c.cy) / c.fy * z));
  m.anchors.push_back(z);
  for (int i = 0; i < 6; ++i) m.scalings.push_back(log_scale);
  m.rotations.insert(m.rotations.end(), {1.f, 0.f, 0.f, 0.f});
  m.opacity_logits.push_back(0.f);
  m.offsets.resize(m.offsets.size() + 3 * m.config.n_offsets, 0.1f);
  m.features.resize(m.features.size() + m.config.feat_dim, 0.5f);
  scene->names.push_back(name);
}

TEST(ScaffoldPrefilter, EdgeCases) {
  EdgeScene scene = MakeEdgeScene();
  std::map<std::string, bool> expected;
  const auto add = [&](const std::string& name, double u, double v, float z, bool visible, float log_scale = -12.f) {
    AddAnchor(&scene, name, u, v, z, log_scale);
    expected[name] = visible;
  };
  add("centre", 34.5, 24.5, 2.0f, true);
  add("behind the camera", 34.5, 24.5, -1.0f, false);
  add("at the camera", 34.5, 24.5, 0.0f, false);
  add("on the near plane", 34.5, 24.5, 0.2f, false);  // z > near is strict
  add("just beyond the near plane", 34.5, 24.5, std::nextafter(0.2f, 1.0f), true);
  add("just before the near plane", 34.5, 24.5, std::nextafter(0.2f, 0.0f), false);
  // No x/y frustum test: a centre off the image is visible while the tile
  // rectangle is non-empty. Left: (u + 3 + 15) / 16 truncates to 1 iff u >= -2.
  add("left, footprint touching tile 0", -1.5, 24.5, 2.0f, true);
  add("left, footprint short of tile 0", -2.5, 24.5, 2.0f, false);
  // Right: (u - 3) / 16 must stay below the grid's 5 tiles (80 px), beyond the
  // image's 70 px.
  add("right, in the grid's last tile", 82.5, 24.5, 2.0f, true);
  add("right, beyond the grid", 83.5, 24.5, 2.0f, false);
  add("top, footprint touching", 34.5, -1.5, 2.0f, true);
  add("top, footprint short", 34.5, -2.5, 2.0f, false);
  add("bottom, in the grid's last tile", 34.5, 66.5, 2.0f, true);
  add("bottom, beyond the grid", 34.5, 67.5, 2.0f, false);
  add("corner, both touching", -1.5, 66.5, 2.0f, true);
  add("corner, one short", -2.5, 66.5, 2.0f, false);
  // A big anchor far off-screen whose 3-sigma footprint reaches the image.
  add("big, off-screen, reaching in", -100.0, 24.5, 2.0f, true, std::log(2.0f));
  add("big, far off-screen", -400.0, 24.5, 2.0f, false, std::log(2.0f));
  ASSERT_EQ(scene.model.Validate(), "");

  const std::vector<uint32_t> visible = PrefilterAnchors(scene.model, scene.camera, Rigid3d(), 0.2);
  const std::set<uint32_t> got(visible.begin(), visible.end());
  for (std::size_t a = 0; a < scene.names.size(); ++a) {
    const std::string& name = scene.names[a];
    EXPECT_EQ(got.count(static_cast<uint32_t>(a)) > 0, expected[name]) << name;
    const RefVisibility ref = RefPrefilterAnchor(scene.model, a, scene.camera, Rigid3d(), 0.2);
    if (!ref.borderline) {
      EXPECT_EQ(ref.visible, expected[name]) << "reference: " << name;
    }
  }

  // The decode decodes exactly those anchors.
  GaussianCloud cloud;
  std::vector<uint32_t> elements;
  ScaffoldDecodeSummary summary;
  ScaffoldDecoder().Decode(scene.model, scene.camera, Rigid3d(), {}, &cloud, &elements, &summary);
  EXPECT_EQ(summary.num_visible_anchors, visible.size());
  for (uint32_t e : elements) EXPECT_TRUE(got.count(e / scene.model.config.n_offsets));

  // A larger near plane removes the anchors at depth 2.
  EXPECT_TRUE(PrefilterAnchors(scene.model, scene.camera, Rigid3d(), 2.5).empty());
}

TEST(ScaffoldDecoder, EmptyAndFullyCulledModels) {
  EdgeScene scene = MakeEdgeScene();
  GaussianCloud cloud;
  cloud.resize(5);  // stale content is replaced
  std::vector<uint32_t> elements = {1, 2};
  ScaffoldDecoder decoder;
  decoder.Decode(scene.model, scene.camera, Rigid3d(), {}, &cloud, &elements);
  EXPECT_EQ(cloud.size(), 0u);
  EXPECT_EQ(cloud.Validate(), "");
  EXPECT_TRUE(elements.empty());
  AddAnchor(&scene, "behind", 30, 20, -3.0f);
  decoder.Decode(scene.model, scene.camera, Rigid3d(), {}, &cloud, &elements);
  EXPECT_EQ(cloud.size(), 0u);
}

// ---------------------------------------------------------------------------
// (c) Identical bytes for any thread count.

TEST(ScaffoldDecoder, IdenticalForAnyThreadCount) {
  const Flavour flavour{"threads", true, true, false, false, 4, -1, 32, 10};
  const ScaffoldGsModel model = RandomModel(flavour, 6000, 5);
  const PinholeCamera camera = DecoderTestCamera();
  const Rigid3d pose = DecoderTestPose();
  GaussianCloud first;
  std::vector<uint32_t> first_elements;
  ScaffoldDecoder decoder;  // one decoder: its reused workspace must not leak state between views
  for (int threads : {1, 2, 0, 1}) {
    ScaffoldDecodeOptions options;
    options.num_threads = threads;
    GaussianCloud cloud;
    std::vector<uint32_t> elements;
    ScaffoldDecodeSummary summary;
    decoder.Decode(model, camera, pose, options, &cloud, &elements, &summary);
    ASSERT_GT(summary.num_visible_anchors, 4 * render_internal::kScaffoldChunkAnchors);
    if (first.size() == 0) {
      first = cloud;
      first_elements = elements;
      continue;
    }
    SCOPED_TRACE("threads " + std::to_string(threads));
    ASSERT_EQ(cloud.size(), first.size());
    EXPECT_EQ(elements, first_elements);
    const auto same_bytes = [](const std::vector<float>& a, const std::vector<float>& b) {
      return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
    };
    EXPECT_TRUE(same_bytes(cloud.means, first.means));
    EXPECT_TRUE(same_bytes(cloud.log_scales, first.log_scales));
    EXPECT_TRUE(same_bytes(cloud.rotations, first.rotations));
    EXPECT_TRUE(same_bytes(cloud.opacity_logits, first.opacity_logits));
    EXPECT_TRUE(same_bytes(cloud.sh, first.sh));
  }
}

// ---------------------------------------------------------------------------
// (d) Validation: std::invalid_argument with a sentence naming the field.

void ExpectThrowsNaming(const std::function<void()>& call, const std::string& field) {
  try {
    call();
    ADD_FAILURE() << "no exception; expected one naming " << field;
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
  }
}

TEST(ScaffoldDecoder, ValidatesOptionsModelAndCamera) {
  const Flavour flavour{"validate", true, false, false, false, 3, -1, 8, 3};
  const ScaffoldGsModel model = RandomModel(flavour, 20, 9);
  const PinholeCamera camera = DecoderTestCamera();
  const Rigid3d pose = DecoderTestPose();
  GaussianCloud cloud;
  ScaffoldDecoder decoder;
  const auto decode = [&](const ScaffoldGsModel& m, const PinholeCamera& cam, const ScaffoldDecodeOptions& o) {
    return [&, m, cam, o] { decoder.Decode(m, cam, pose, o, &cloud, nullptr); };
  };
  EXPECT_NO_THROW(decode(model, camera, {})());

  for (double near : {0.0, -1.0, std::nan(""), double(INFINITY)}) {
    ScaffoldDecodeOptions o;
    o.near_plane = near;
    EXPECT_NE(o.Validate(), "");
    ExpectThrowsNaming(decode(model, camera, o), "near_plane");
    ExpectThrowsNaming([&] { PrefilterAnchors(model, camera, pose, near); }, "near_plane");
  }
  ScaffoldDecodeOptions o;
  o.appearance_index = -2;
  ExpectThrowsNaming(decode(model, camera, o), "appearance_index");
  o.appearance_index = model.num_appearance_embeddings;  // one past the last row
  ExpectThrowsNaming(decode(model, camera, o), "appearance_index");
  o.appearance_index = model.num_appearance_embeddings - 1;
  EXPECT_NO_THROW(decode(model, camera, o)());
  o = {};
  o.num_threads = -1;
  ExpectThrowsNaming(decode(model, camera, o), "num_threads");

  PinholeCamera bad_camera = camera;
  bad_camera.width = 0;
  ExpectThrowsNaming(decode(model, bad_camera, {}), "camera");
  bad_camera = camera;
  bad_camera.fx = std::nan("");
  ExpectThrowsNaming(decode(model, bad_camera, {}), "camera");
  Rigid3d bad_pose = pose;
  bad_pose.translation.x() = INFINITY;
  ExpectThrowsNaming([&] { decoder.Decode(model, camera, bad_pose, {}, &cloud, nullptr); }, "cam_from_world");
  ExpectThrowsNaming([&] { decoder.Decode(model, camera, pose, {}, nullptr, nullptr); }, "cloud");

  const auto broken = [&](const std::function<void(ScaffoldGsModel&)>& edit, const std::string& field) {
    ScaffoldGsModel m = model;
    edit(m);
    ExpectThrowsNaming(decode(m, camera, {}), field);
  };
  broken([](ScaffoldGsModel& m) { m.features.pop_back(); }, "features");
  broken([](ScaffoldGsModel& m) { m.offsets.push_back(0.f); }, "offsets");
  broken([](ScaffoldGsModel& m) { m.scalings.pop_back(); }, "scalings");
  broken([](ScaffoldGsModel& m) { m.rotations.pop_back(); }, "rotations");
  broken([](ScaffoldGsModel& m) { m.anchors.pop_back(); }, "anchors");
  broken([](ScaffoldGsModel& m) { m.opacity_mlp.output.bias.pop_back(); }, "opacity_mlp");
  broken([](ScaffoldGsModel& m) { m.cov_mlp.hidden.in += 1; }, "cov_mlp");
  broken([](ScaffoldGsModel& m) { m.color_mlp.hidden.weight.pop_back(); }, "color_mlp");
  broken([](ScaffoldGsModel& m) { m.feature_bank_mlp = {}; }, "feature_bank_mlp");
  broken([](ScaffoldGsModel& m) { m.appearance_embedding.pop_back(); }, "appearance_embedding");
  broken([](ScaffoldGsModel& m) { m.config.n_offsets = 0; }, "n_offsets");
  broken([](ScaffoldGsModel& m) { m.config.feat_dim = 6; }, "feat_dim");  // not a multiple of 4, with the bank
}

// ---------------------------------------------------------------------------
// The output conversions stay finite and accurate at the extremes.

TEST(ScaffoldDecoder, StableOutputConversions) {
  // Each value three times over 3 x 16 + 5 entries: both the vectorised
  // body and the scalar tail of the array functions see it.
  const auto spread = [](std::vector<float> values) {
    std::vector<float> out;
    while (out.size() < 53) out.insert(out.end(), values.begin(), values.end());
    out.resize(53);
    return out;
  };
  const std::vector<float> z =
      spread({1e-30f, 1e-6f, 0.01f, 0.5f, 3.0f, 9.0f, 20.0f, 44.0f, 50.0f, 1e3f, 1e38f, 3.4e38f});
  std::vector<float> logit(z.size());
  render_internal::LogitOfTanh(z.data(), logit.data(), z.size());
  for (std::size_t i = 0; i < z.size(); ++i) {
    ASSERT_TRUE(std::isfinite(logit[i])) << z[i];
    const double opacity = 1.0 / (1.0 + std::exp(-double(logit[i])));
    EXPECT_NEAR(opacity, std::tanh(double(z[i])), 1e-6 * std::tanh(double(z[i]))) << z[i];
    // The renderer's float sigmoid gives 1 where float tanh does.
    if (std::tanh(z[i]) == 1.0f) {
      EXPECT_EQ(1.0f / (1.0f + std::exp(-logit[i])), 1.0f) << z[i];
    }
  }
  const std::vector<float> x = spread({-200.0f, -87.0f, -30.0f, -1.0f, -1e-8f, 0.0f, 2.0f, 17.0f, 40.0f, 200.0f});
  std::vector<float> log_sigmoid = x;  // in place
  render_internal::LogSigmoid(log_sigmoid.data(), log_sigmoid.data(), x.size());
  for (std::size_t i = 0; i < x.size(); ++i) {
    ASSERT_TRUE(std::isfinite(log_sigmoid[i])) << x[i];
    const double want = -std::log1p(std::exp(-double(x[i])));
    // An absolute error in a log-scale is the scale's relative error.
    EXPECT_NEAR(log_sigmoid[i], want, 1e-7 + 1e-6 * std::abs(want)) << x[i];
  }
  // A value's result does not depend on its position in the buffer (SIMD
  // body or tail) or on the buffer's alignment.
  for (std::size_t shift = 1; shift < 9; ++shift) {
    std::vector<float> shifted(shift, 0.5f);
    shifted.insert(shifted.end(), z.begin(), z.end());
    std::vector<float> out(shifted.size());
    render_internal::LogitOfTanh(shifted.data(), out.data(), shifted.size());
    EXPECT_EQ(std::vector<float>(out.begin() + shift, out.end()), logit) << "shift " << shift;
    render_internal::ShDcOfColourLogit(shifted.data() + 1, out.data() + 1, shifted.size() - 1);
    std::vector<float> reference(z.size());
    render_internal::ShDcOfColourLogit(z.data(), reference.data(), z.size());
    EXPECT_EQ(std::vector<float>(out.begin() + shift, out.end()), reference) << "shift " << shift;
  }
}

// The decoded cloud is an ordinary cloud for the renderer.
TEST(ScaffoldDecoder, DecodedCloudRenders) {
  const ScaffoldGsModel model = RandomModel(Flavour{"render"}, 400, 12);
  const PinholeCamera camera = DecoderTestCamera();
  const Rigid3d pose = DecoderTestPose();
  GaussianCloud cloud;
  ScaffoldDecoder().Decode(model, camera, pose, {}, &cloud, nullptr);
  ASSERT_GT(cloud.size(), 0u);
  RenderOptions options;
  options.near_plane = 0.2;
  RenderSummary summary;
  const RenderResult result = Render(cloud, camera, pose, options, {}, &summary);
  EXPECT_GT(summary.num_visible, 0u);
  double coverage = 0;
  for (float a : result.alpha) coverage += a;
  EXPECT_GT(coverage, 0.0);
}


// ---------------------------------------------------------------------------
// (e) The fixtures: checkpoints trained and saved by the reference code
// (TorchScript MLPs, the anchor PLY, cfg_args), each with views decoded by
// the reference's own prefilter_voxel + generate_neural_gaussians.

struct FixtureGaussian {
  uint32_t element = 0;
  double values[14];  // x y z opacity scale_xyz qw qx qy qz r g b
};

std::vector<FixtureGaussian> ReadFixtureCsv(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in) << path;
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "element,x,y,z,opacity,scale_x,scale_y,scale_z,qw,qx,qy,qz,r,g,b") << path;
  std::vector<FixtureGaussian> rows;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    std::replace(line.begin(), line.end(), ',', ' ');
    std::istringstream fields(line);
    FixtureGaussian g;
    fields >> g.element;
    for (double& v : g.values) fields >> v;
    EXPECT_FALSE(fields.fail()) << path << ": " << line;
    rows.push_back(g);
  }
  return rows;
}

std::vector<uint32_t> ReadFixtureVisible(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in) << path;
  std::vector<uint32_t> visible;
  for (uint32_t a; in >> a;) visible.push_back(a);
  return visible;
}

// The decoded Gaussian i in the fixture's columns (activated values).
std::array<double, 14> FixtureColumns(const GaussianCloud& cloud, std::size_t i) {
  const RefGaussian g = Activated(cloud, i, 0);
  return {g.mean[0],  g.mean[1],  g.mean[2],  g.opacity, g.scale[0], g.scale[1], g.scale[2],
          g.quat[0],  g.quat[1],  g.quat[2],  g.quat[3], g.rgb[0],   g.rgb[1],   g.rgb[2]};
}

class ScaffoldFixture : public ::testing::TestWithParam<std::string> {};

TEST_P(ScaffoldFixture, DecodesAsTheReference) {
  static const char* kColumns[14] = {"x", "y", "z", "opacity", "scale_x", "scale_y", "scale_z",
                                     "qw", "qx", "qy", "qz", "r", "g", "b"};
  const std::string folder = std::string(UGS_SOURCE_DIR) + "/tests/fixtures/scaffold_gs/" + GetParam();
  ASSERT_TRUE(std::filesystem::exists(folder + "/expected/views.json")) << folder;
  const ScaffoldGsModel model = ReadScaffoldCheckpoint(folder);
  ASSERT_EQ(model.Validate(), "");
  std::ifstream views_file(folder + "/expected/views.json");
  const nlohmann::json views = nlohmann::json::parse(views_file);
  ASSERT_FALSE(views.empty());
  ScaffoldDecoder decoder;
  double worst_relative[14] = {};
  for (const nlohmann::json& view : views) {
    const std::string camera_file = view.at("camera").get<std::string>();
    SCOPED_TRACE(GetParam() + "/" + camera_file);
    const std::string stem = camera_file.substr(0, camera_file.find(".camera.json"));
    const CameraJson camera = ReadCameraJson(folder + "/expected/" + camera_file);
    ScaffoldDecodeOptions options;
    options.near_plane = 0.2;
    options.appearance_index = view.at("appearance_index").get<int>();

    const std::vector<uint32_t> expected_visible = ReadFixtureVisible(folder + "/expected/" + stem + ".visible.txt");
    EXPECT_EQ(PrefilterAnchors(model, camera.camera, camera.cam_from_world, options.near_plane), expected_visible);

    GaussianCloud cloud;
    std::vector<uint32_t> elements;
    ScaffoldDecodeSummary summary;
    decoder.Decode(model, camera.camera, camera.cam_from_world, options, &cloud, &elements, &summary);
    EXPECT_EQ(summary.num_visible_anchors, expected_visible.size());
    const std::vector<FixtureGaussian> expected = ReadFixtureCsv(folder + "/expected/" + stem + ".csv");
    std::vector<uint32_t> expected_elements;
    for (const FixtureGaussian& g : expected) expected_elements.push_back(g.element);
    ASSERT_EQ(elements, expected_elements) << "kept elements differ";
    const Eigen::Vector3d centre = CameraCentreInWorld(camera.cam_from_world);
    for (std::size_t i = 0; i < expected.size(); ++i) {
      const std::array<double, 14> got = FixtureColumns(cloud, i);
      const uint32_t e = expected[i].element;
      // The double reference, to tell in a failure whose rounding it is.
      const int k = model.config.n_offsets;
      const RefGaussian r = RefDecodeAnchor(model, e / k, centre, options.appearance_index).all[e % k];
      const double ref[14] = {r.mean[0], r.mean[1], r.mean[2], r.opacity, r.scale[0], r.scale[1], r.scale[2],
                              r.quat[0], r.quat[1], r.quat[2], r.quat[3], r.rgb[0],   r.rgb[1],   r.rgb[2]};
      for (int c = 0; c < 14; ++c) {
        const double want = expected[i].values[c];
        // 1e-5 relative. A quaternion component is relative to the unit
        // quaternion it belongs to: a component near 0 carries the float32
        // rounding of the whole normalisation (the fixture's own error against
        // double is ~5e-7 there). The 1e-7 floor covers opacities near 0.
        const bool quaternion = c >= 7 && c < 11;
        const double scale = quaternion ? 1.0 : std::max(std::abs(got[c]), std::abs(want));
        EXPECT_LE(std::abs(got[c] - want), 1e-5 * scale + 1e-7)
            << "element " << e << " " << kColumns[c] << ": got " << got[c] << ", want " << want << ", double "
            << ref[c];
        if (scale > 1e-3) worst_relative[c] = std::max(worst_relative[c], std::abs(got[c] - want) / scale);
      }
    }
  }
  std::ostringstream worst;
  for (int c = 0; c < 14; ++c) worst << " " << kColumns[c] << " " << worst_relative[c];
  std::cout << "[ fixture ] " << GetParam() << " worst relative differences:" << worst.str() << "\n";
}

INSTANTIATE_TEST_SUITE_P(Cases, ScaffoldFixture, ::testing::Values("default", "full", "unite"),
                         [](const ::testing::TestParamInfo<std::string>& info) { return info.param; });

}  // namespace
}  // namespace ugs
