#include "ugs/training/scaffold_init.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "point_knn.h"
#include "ugs/mapper/scaffold_model_init.h"

namespace ugs {

std::string ScaffoldInitOptions::Validate() const {
  if (std::string error = config.Validate(); !error.empty()) return "config: " + error;
  if (!(config.voxel_size >= 0)) return "config.voxel_size must be >= 0 (0: automatic), got " +
                                        std::to_string(config.voxel_size);
  if (!std::isfinite(voxel_factor) || voxel_factor <= 0)
    return "voxel_factor must be positive and finite, got " + std::to_string(voxel_factor);
  return "";
}

ScaffoldGsModel InitialScaffoldModel(const std::vector<Eigen::Vector3d>& points, const ScaffoldInitOptions& options,
                                     int num_views, ScaffoldInitSummary* summary) {
  if (std::string error = options.Validate(); !error.empty())
    throw std::invalid_argument("ScaffoldInitOptions: " + error);
  if (points.empty()) throw std::invalid_argument("InitialScaffoldModel: no initial points");
  for (std::size_t i = 0; i < points.size(); ++i)
    if (!points[i].allFinite())
      throw std::invalid_argument("InitialScaffoldModel: initial point " + std::to_string(i) + " is not finite");
  double voxel = options.config.voxel_size;
  const bool automatic = !(voxel > 0);
  if (automatic) {
    std::vector<double> d = training_internal::MeanSquaredKnnDistance(points);
    std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
    voxel = options.voxel_factor * std::sqrt(d[d.size() / 2]);
    if (!(voxel > 0)) throw std::invalid_argument("InitialScaffoldModel: the initial points coincide; give a voxel size");
  }
  // unique(round(p / voxel)) * voxel, sorted lexicographically (np.unique).
  std::vector<Eigen::Matrix<int64_t, 3, 1>> cells(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) cells[i] = (points[i] / voxel).array().round().cast<int64_t>();
  const auto less = [](const auto& a, const auto& b) {
    return std::lexicographical_compare(a.data(), a.data() + 3, b.data(), b.data() + 3);
  };
  std::sort(cells.begin(), cells.end(), less);
  cells.erase(std::unique(cells.begin(), cells.end()), cells.end());

  ScaffoldGsModel model;
  model.config = options.config;
  model.config.voxel_size = voxel;
  const std::size_t n = cells.size(), k = model.config.n_offsets;
  std::vector<Eigen::Vector3d> anchors(n);
  model.anchors.resize(3 * n);
  for (std::size_t a = 0; a < n; ++a) {
    anchors[a] = cells[a].cast<double>() * voxel;
    for (int c = 0; c < 3; ++c) model.anchors[3 * a + c] = static_cast<float>(anchors[a][c]);
  }
  const std::vector<double> d2 = training_internal::MeanSquaredKnnDistance(anchors);
  model.scalings.resize(6 * n);
  for (std::size_t a = 0; a < n; ++a) {
    const float s = static_cast<float>(std::log(std::sqrt(std::max(d2[a], 1e-7))));
    std::fill(model.scalings.begin() + 6 * a, model.scalings.begin() + 6 * a + 6, s);
  }
  model.offsets.assign(3 * n * k, 0.0f);
  InitialiseScaffoldParameters(num_views, options.seed, /*feature_sigma=*/0.0, &model);
  if (summary) *summary = {points.size(), n, voxel, automatic};
  return model;
}

}  // namespace ugs
