// One small Ceres problem per point: 3 parameters, 2 residuals per
// observation. Points are independent once the poses are fixed, so they are
// solved in parallel (one problem per task) and the result of each does not
// depend on how the points are scheduled.
#include "point_refinement.h"

#include <ceres/ceres.h>

#include <cmath>

namespace ugs::triangulation_internal {
namespace {

struct ReprojectionResidual {
  ReprojectionResidual(const ViewGeometry& view, const Eigen::Vector2d& pixel)
      : fx(view.fx), fy(view.fy), cx(view.cx), cy(view.cy), u(pixel.x()), v(pixel.y()) {
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) R[3 * r + c] = view.R(r, c);
      t[r] = view.t[r];
    }
  }

  template <typename T>
  bool operator()(const T* x, T* residual) const {
    T x_cam[3];
    for (int r = 0; r < 3; ++r) x_cam[r] = R[3 * r] * x[0] + R[3 * r + 1] * x[1] + R[3 * r + 2] * x[2] + t[r];
    if (!(x_cam[2] > T(1e-12))) return false;  // behind the camera: Ceres rejects the step
    residual[0] = fx * x_cam[0] / x_cam[2] + cx - u;
    residual[1] = fy * x_cam[1] / x_cam[2] + cy - v;
    return true;
  }

  double R[9], t[3];
  double fx, fy, cx, cy, u, v;
};

}  // namespace

bool RefinePoint(const std::vector<PointObservation>& observations, double huber_px, Eigen::Vector3d* point) {
  double x[3] = {point->x(), point->y(), point->z()};
  ceres::Problem problem;
  ceres::LossFunction* loss = new ceres::HuberLoss(huber_px);  // shared: the problem deletes it once
  for (const PointObservation& o : observations) {
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<ReprojectionResidual, 2, 3>(
                                 new ReprojectionResidual(*o.view, o.pixel)),
                             loss, x);
  }
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  options.max_num_iterations = 20;
  options.function_tolerance = 1e-8;
  options.gradient_tolerance = 1e-12;
  options.parameter_tolerance = 1e-10;
  options.num_threads = 1;
  options.logging_type = ceres::SILENT;
  options.minimizer_progress_to_stdout = false;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  if (!summary.IsSolutionUsable() || !std::isfinite(x[0]) || !std::isfinite(x[1]) || !std::isfinite(x[2])) {
    return false;
  }
  *point = Eigen::Vector3d(x[0], x[1], x[2]);
  return true;
}

}  // namespace ugs::triangulation_internal
