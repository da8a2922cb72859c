#include "synthetic_scaffold.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <random>

#include "render_support/scaffold_models.h"
#include "ugs/render/internal/scaffold_decode.h"

namespace ugs::tools {

ScaffoldGsModel VoxelisedScaffoldModel(const GaussianCloud& cloud, double voxel, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  // np.unique(round(p / v)) * v: sorted cells.
  std::map<std::array<int, 3>, std::vector<std::size_t>> cells;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    std::array<int, 3> cell;
    for (int c = 0; c < 3; ++c) cell[c] = static_cast<int>(std::lround(cloud.means[3 * i + c] / voxel));
    cells[cell].push_back(i);
  }
  ScaffoldGsModel model;
  model.config.voxel_size = voxel;
  const int k = model.config.n_offsets, f = model.config.feat_dim;
  const float log_voxel = static_cast<float>(std::log(voxel));
  for (const auto& [cell, members] : cells) {
    float anchor[3];
    for (int c = 0; c < 3; ++c) anchor[c] = static_cast<float>(cell[c] * voxel);
    model.anchors.insert(model.anchors.end(), anchor, anchor + 3);
    // Offsets in units of the voxel (scaling[0:3] = log(voxel), as grown
    // anchors start).
    for (int j = 0; j < k; ++j) {
      const std::size_t g = members[j % members.size()];
      const float jitter = j < int(members.size()) ? 0.0f : 0.1f;
      for (int c = 0; c < 3; ++c)
        model.offsets.push_back((cloud.means[3 * g + c] - anchor[c]) / float(voxel) + jitter * normal(rng));
    }
    double mean_scale = 0;
    for (std::size_t g : members)
      for (int c = 0; c < 3; ++c) mean_scale += std::exp(double(cloud.log_scales[3 * g + c])) / (3.0 * members.size());
    const float base = static_cast<float>(std::log(2.0 * mean_scale));  // sigmoid(cov) is ~0.5
    model.scalings.insert(model.scalings.end(), {log_voxel, log_voxel, log_voxel, base, base, base});
    model.rotations.insert(model.rotations.end(), {1.f, 0.f, 0.f, 0.f});
    model.opacity_logits.push_back(-2.1972246f);  // logit(0.1)
    for (int i = 0; i < f; ++i) model.features.push_back(normal(rng));
  }
  test::RandomTwoLayerMlp(rng, f + 3, f, k, &model.opacity_mlp);
  test::RandomTwoLayerMlp(rng, f + 3, f, 7 * k, &model.cov_mlp);
  test::RandomTwoLayerMlp(rng, f + 3, f, 3 * k, &model.color_mlp);
  return model;
}

void CalibrateKeptFraction(ScaffoldGsModel* model, const std::vector<PosedImage>& views, double fraction) {
  const int k = model->config.n_offsets;
  std::vector<std::vector<float>> per_offset(k);
  render_internal::ScaffoldDecodeWorkspace workspace;
  render_internal::ScaffoldViewActivations act;
  for (std::size_t v = 0; v < views.size(); v += std::max<std::size_t>(1, views.size() / 5)) {
    render_internal::DecodeScaffoldView(*model, views[v].camera, views[v].cam_from_world, {}, &workspace, &act,
                                        nullptr, nullptr);
    for (std::size_t i = 0; i < act.opacity_pre.size(); ++i) per_offset[i % k].push_back(act.opacity_pre[i]);
  }
  for (int j = 0; j < k; ++j) {
    std::vector<float>& z = per_offset[j];
    if (z.empty()) continue;
    const std::size_t q = static_cast<std::size_t>((1.0 - fraction) * (z.size() - 1));
    std::nth_element(z.begin(), z.begin() + q, z.end());
    model->opacity_mlp.output.bias[j] -= z[q];
  }
}

}  // namespace ugs::tools
