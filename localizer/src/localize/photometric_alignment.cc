#include "ugs/localize/photometric_alignment.h"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <iomanip>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>

#include "grey.h"
#include "ugs/localize/particles.h"

namespace ugs {
namespace {

using Clock = std::chrono::steady_clock;
using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

// The query at one level: grey, blurred.
struct Level {
  PinholeCamera camera;         // the level's
  PinholeCamera render_camera;  // supersampled
  cv::Mat query;                // CV_32F
};

// One render at one pose, linearised: the normal equations of the
// Huber-weighted residuals and the ZNCC they came from.
struct Linearisation {
  bool valid = false;
  std::string why;  // when not valid
  double zncc = -1;
  Matrix6d hessian = Matrix6d::Zero();
  Vector6d gradient = Vector6d::Zero();
  double median_depth = 0;
};

cv::Mat Blurred(const cv::Mat& grey, double sigma) {
  if (sigma <= 0) return grey;
  cv::Mat out;
  cv::GaussianBlur(grey, out, cv::Size(0, 0), sigma, sigma, cv::BORDER_REPLICATE);
  return out;
}

cv::Mat Plane(const std::vector<float>& values, int width, int height, int channels = 1) {
  return cv::Mat(height, width, CV_32FC(channels), const_cast<float*>(values.data())).clone();
}

cv::Mat AreaResize(const cv::Mat& m, const PinholeCamera& to) {
  cv::Mat out;
  cv::resize(m, out, cv::Size(to.width, to.height), 0, 0, cv::INTER_AREA);
  return out;
}

Rigid3d ApplyStep(const Rigid3d& cam_from_world, const Vector6d& step) {
  // Left perturbation in the camera frame: rotation step(0..2), translation step(3..5).
  const Eigen::Vector3d w = step.head<3>();
  const double angle = w.norm();
  const Eigen::Quaterniond dq =
      angle > 0 ? Eigen::Quaterniond(Eigen::AngleAxisd(angle, w / angle)) : Eigen::Quaterniond::Identity();
  return Rigid3d(dq, step.tail<3>()) * cam_from_world;
}

Linearisation Linearise(Renderer& renderer, const GaussianCloud& map, const Level& level, const Rigid3d& pose,
                        const PhotometricAlignmentOptions& o, bool with_jacobian = true) {
  Linearisation out;
  RenderResult render;
  renderer.Render(map, level.render_camera, pose, o.render, {}, &render);
  const int rw = render.width, rh = render.height;
  std::vector<float> depth_valid(render.depth_median.size());
  for (std::size_t i = 0; i < depth_valid.size(); ++i) depth_valid[i] = render.depth_median[i] > 0 ? 1.f : 0.f;
  cv::Mat rgb = AreaResize(Plane(render.rgb, rw, rh, 3), level.camera);
  const cv::Mat alpha = AreaResize(Plane(render.alpha, rw, rh), level.camera);
  const cv::Mat depth = AreaResize(Plane(render.depth_median, rw, rh), level.camera);
  const cv::Mat valid_share = AreaResize(Plane(depth_valid, rw, rh), level.camera);
  cv::Mat grey;
  cv::cvtColor(rgb, grey, cv::COLOR_RGB2GRAY);  // BT.601, as GreyFloat
  grey = Blurred(grey, o.blur_sigma);

  const PinholeCamera& c = level.camera;
  const int w = c.width, h = c.height;
  // Usable pixels and the gain/offset fit query ~ a * render + b.
  std::vector<int> pixels;
  double sq = 0, sr = 0, sqq = 0, srr = 0, sqr = 0;
  std::vector<double> depths;
  for (int y = 1; y + 1 < h; ++y)
    for (int x = 1; x + 1 < w; ++x) {
      if (alpha.at<float>(y, x) < o.min_alpha || valid_share.at<float>(y, x) < 0.999f) continue;
      pixels.push_back(y * w + x);
      const double q = level.query.at<float>(y, x), r = grey.at<float>(y, x);
      sq += q, sr += r, sqq += q * q, srr += r * r, sqr += q * r;
      depths.push_back(depth.at<float>(y, x));
    }
  const double n = double(pixels.size());
  if (n < o.min_valid_fraction * w * h) {
    std::ostringstream why;
    why << "the map covers " << int(n) << " of " << w * h << " pixels at " << w << " px";
    out.why = why.str();
    return out;
  }
  const double var_q = sqq / n - (sq / n) * (sq / n), var_r = srr / n - (sr / n) * (sr / n);
  const double cov = sqr / n - (sq / n) * (sr / n);
  if (!(var_r > 1e-8) || !(var_q > 1e-8)) {
    out.why = "the render or the query is uniform at " + std::to_string(w) + " px";
    return out;
  }
  out.zncc = cov / std::sqrt(var_q * var_r);
  const double gain = cov / var_r, offset = sq / n - gain * sr / n;
  std::nth_element(depths.begin(), depths.begin() + depths.size() / 2, depths.end());
  out.median_depth = depths[depths.size() / 2];
  out.valid = true;
  if (!with_jacobian) return out;

  for (int index : pixels) {
    const int x = index % w, y = index / w;
    const double z = depth.at<float>(y, x);
    const double residual = level.query.at<float>(y, x) - (gain * grey.at<float>(y, x) + offset);
    const double gx = 0.5 * (grey.at<float>(y, x + 1) - grey.at<float>(y, x - 1));
    const double gy = 0.5 * (grey.at<float>(y + 1, x) - grey.at<float>(y - 1, x));
    const Eigen::Vector3d X((x - c.cx) / c.fx * z, (y - c.cy) / c.fy * z, z);
    // d pixel / d X, then d X / d (rotation, translation) = [-[X]x | I].
    Eigen::Matrix<double, 2, 3> dpi;
    dpi << c.fx / z, 0, -c.fx * X.x() / (z * z), 0, c.fy / z, -c.fy * X.y() / (z * z);
    Eigen::Matrix<double, 3, 6> dX;
    dX << 0, X.z(), -X.y(), 1, 0, 0,  //
        -X.z(), 0, X.x(), 0, 1, 0,    //
        X.y(), -X.x(), 0, 0, 0, 1;
    // The render moved by the step shows at this pixel what was one image
    // displacement back: render'(p) ~ render(p) - grad . dp, so the
    // residual's derivative is +gain * grad . dp/dstep.
    const Eigen::Matrix<double, 1, 6> J = gain * (Eigen::RowVector2d(gx, gy) * dpi * dX);
    const double abs_r = std::abs(residual);
    const double weight = abs_r <= o.huber_threshold ? 1.0 : o.huber_threshold / abs_r;
    out.hessian += weight * J.transpose() * J;
    out.gradient += weight * J.transpose() * residual;
  }
  return out;
}

// Image motion of a step at the median depth (level pixels), for the stop test.
double StepPixels(const Vector6d& step, const PinholeCamera& c, double depth) {
  return c.fx * (step.head<3>().norm() + step.tail<3>().norm() / std::max(depth, 1e-6));
}

}  // namespace

std::string PhotometricAlignmentOptions::Validate() const {
  std::ostringstream out;
  if (widths.empty()) out << "widths must hold at least one width";
  for (std::size_t i = 0; i < widths.size() && out.str().empty(); ++i)
    if (widths[i] < 8) out << "widths[" << i << "] must be >= 8, got " << widths[i];
    else if (i > 0 && widths[i] <= widths[i - 1])
      out << "widths must increase (coarse to fine), widths[" << i << "] is " << widths[i];
  if (!out.str().empty()) return out.str();
  if (render_supersampling < 1 || render_supersampling > 8)
    out << "render_supersampling must be in [1, 8], got " << render_supersampling;
  else if (max_render_width < 8)
    out << "max_render_width must be >= 8, got " << max_render_width;
  else if (max_iterations_per_level < 1)
    out << "max_iterations_per_level must be >= 1, got " << max_iterations_per_level;
  else if (!(blur_sigma >= 0) || !std::isfinite(blur_sigma))
    out << "blur_sigma must be >= 0, got " << blur_sigma;
  else if (!(huber_threshold > 0) || !std::isfinite(huber_threshold))
    out << "huber_threshold must be > 0, got " << huber_threshold;
  else if (!(min_alpha >= 0 && min_alpha <= 1))
    out << "min_alpha must be in [0, 1], got " << min_alpha;
  else if (!(min_valid_fraction > 0 && min_valid_fraction <= 1))
    out << "min_valid_fraction must be in (0, 1], got " << min_valid_fraction;
  else if (!(step_tolerance_px > 0) || !std::isfinite(step_tolerance_px))
    out << "step_tolerance_px must be > 0, got " << step_tolerance_px;
  else if (search_candidates < 0)
    out << "search_candidates must be >= 0, got " << search_candidates;
  else if (!(search_translation >= 0) || !std::isfinite(search_translation))
    out << "search_translation must be >= 0, got " << search_translation;
  else if (!(search_rotation_deg >= 0 && search_rotation_deg <= 90))
    out << "search_rotation_deg must be in [0, 90], got " << search_rotation_deg;
  else if (search_starts < 1)
    out << "search_starts must be >= 1, got " << search_starts;
  else if (!(min_zncc_gain >= 0) || !std::isfinite(min_zncc_gain))
    out << "min_zncc_gain must be >= 0, got " << min_zncc_gain;
  else if (!(min_final_zncc >= -1 && min_final_zncc <= 1))
    out << "min_final_zncc must be in [-1, 1], got " << min_final_zncc;
  else if (!(max_translation > 0) || std::isnan(max_translation))
    out << "max_translation must be > 0, got " << max_translation;
  else if (!(max_rotation_deg > 0 && max_rotation_deg <= 180))
    out << "max_rotation_deg must be in (0, 180], got " << max_rotation_deg;
  else if (std::string e = render.Validate(); !e.empty())
    out << "render: " << e;
  return out.str();
}

namespace {

// The refinement from one start through every level; the ZNCC is the finest
// level's (-1 when the last level could not be evaluated).
struct RefineOutcome {
  Rigid3d cam_from_world;
  double zncc = -1;
  std::string why;  // when zncc is -1
};

// Runs levels [first, last): the ZNCC is that of level last - 1.
RefineOutcome RefineFrom(Renderer& renderer, const GaussianCloud& map, const std::vector<Level>& levels,
                         std::size_t first, std::size_t last, const Rigid3d& start,
                         const PhotometricAlignmentOptions& o, PhotometricAlignmentSummary* summary) {
  RefineOutcome out;
  Rigid3d pose = start;
  for (std::size_t l = first; l < last; ++l) {
    const Level& level = levels[l];
    Linearisation current = Linearise(renderer, map, level, pose, o);
    ++summary->num_renders;
    if (!current.valid) {
      out.why = current.why;
      continue;  // a coarser level may see too little where a finer one does not
    }
    double lambda = 1e-3;
    for (int it = 0; it < o.max_iterations_per_level; ++it) {
      ++summary->num_iterations;
      Matrix6d damped = current.hessian;
      damped.diagonal() += lambda * current.hessian.diagonal().cwiseMax(1e-12);
      const Vector6d step = -damped.ldlt().solve(current.gradient);
      if (!step.allFinite()) break;
      const Rigid3d candidate = ApplyStep(pose, step);
      Linearisation next = Linearise(renderer, map, level, candidate, o);
      ++summary->num_renders;
      if (next.valid && next.zncc > current.zncc) {
        pose = candidate;
        current = std::move(next);
        lambda = std::max(1e-6, lambda * 0.3);
        if (StepPixels(step, level.camera, current.median_depth) < o.step_tolerance_px) break;
      } else {
        lambda *= 10;
        if (lambda > 1e4) break;
      }
    }
    if (l + 1 == last) out.zncc = current.zncc, out.why.clear();
  }
  out.cam_from_world = pose;
  return out;
}


// The Gaussians the alignment can see: each of its renders would project
// the whole map, and a close-up view sees a small part of it. Kept: those
// within the start camera's view cone widened by margin_rad and by slack
// metres (the search range and the refinement's drift), counting each
// Gaussian's 3-sigma extent. (No far cut: what a render at the start
// occludes, a pose the refinement moves to may see.)
GaussianCloud CullToView(const GaussianCloud& map, const PinholeCamera& camera, const Rigid3d& start,
                         double margin_rad, double slack) {
  const double tan_x = std::tan(std::min(1.5, std::atan(0.5 * camera.width / camera.fx) + margin_rad));
  const double tan_y = std::tan(std::min(1.5, std::atan(0.5 * camera.height / camera.fy) + margin_rad));
  const Eigen::Matrix3d R = start.rotation.toRotationMatrix();
  std::vector<std::size_t> kept;
  for (std::size_t i = 0; i < map.size(); ++i) {
    const Eigen::Vector3d p = R * Eigen::Vector3d(map.means[3 * i], map.means[3 * i + 1], map.means[3 * i + 2]) +
                              start.translation;
    const float* ls = &map.log_scales[3 * i];
    const double extent = 3.0 * std::exp(std::max({ls[0], ls[1], ls[2]})) + slack;
    if (p.z() + extent <= 0) continue;
    const double reach = std::max(p.z() + extent, 0.0);
    if (std::abs(p.x()) - extent > tan_x * reach || std::abs(p.y()) - extent > tan_y * reach) continue;
    kept.push_back(i);
  }
  GaussianCloud out;
  out.sh_degree = map.sh_degree;
  out.resize(kept.size());
  const int k3 = map.num_sh_coefficients() * 3;
  for (std::size_t j = 0; j < kept.size(); ++j) {
    const std::size_t i = kept[j];
    std::copy_n(&map.means[3 * i], 3, &out.means[3 * j]);
    std::copy_n(&map.log_scales[3 * i], 3, &out.log_scales[3 * j]);
    std::copy_n(&map.rotations[4 * i], 4, &out.rotations[4 * j]);
    out.opacity_logits[j] = map.opacity_logits[i];
    std::copy_n(&map.sh[k3 * i], k3, &out.sh[k3 * j]);
  }
  return out;
}

Level MakeLevel(const PinholeCamera& camera, const cv::Mat& query_grey, int width,
                const PhotometricAlignmentOptions& options) {
  Level level;
  level.camera = camera.Scaled(std::min(width, camera.width));
  level.render_camera = camera.Scaled(std::min(level.camera.width * options.render_supersampling,
                                               std::max(level.camera.width, options.max_render_width)));
  level.query = Blurred(AreaResize(query_grey, level.camera), options.blur_sigma);
  return level;
}

// The camera seeing margin_rad more on every side: the same focal lengths,
// the image grown about its principal point.
PinholeCamera Widened(const PinholeCamera& camera, double margin_rad) {
  const auto grow = [&](int size, double f, double c, int* new_size, double* new_c) {
    const double half = std::tan(std::min(1.5, std::atan(0.5 * size / f) + margin_rad));
    *new_size = int(std::ceil(2 * f * half));
    *new_c = c + 0.5 * (*new_size - size);
  };
  PinholeCamera wide = camera.WithoutDistortion();
  grow(camera.width, camera.fx, camera.cx, &wide.width, &wide.cx);
  grow(camera.height, camera.fy, camera.cy, &wide.height, &wide.cy);
  return wide;
}

// The Gaussians near the start's view (CullToView) of either model. A
// Scaffold-GS map is decoded once, at the start pose, for the widened view:
// the alignment's steps stay within max_translation / max_rotation_deg of
// it, over which the neural Gaussians' dependence on the viewing direction
// is left out (every render decoding anew would cost more than the render).
GaussianCloud GaussiansNearView(MapRenderer& renderer, const SplatModel& map, const PinholeCamera& camera,
                                const Rigid3d& start, double margin_rad, double slack, const RenderOptions& render) {
  if (const auto* cloud = std::get_if<GaussianCloud>(&map)) return CullToView(*cloud, camera, start, margin_rad, slack);
  ViewGaussians& view = renderer.view();
  view.Update(map, Widened(camera, margin_rad), start, DecodeOptionsFor(render));
  return CullToView(view.cloud(), camera, start, margin_rad, slack);
}

// Why the aligned pose is not to be trusted; empty when it is.
std::string Distrust(const RefineOutcome& best, const Rigid3d& start, double initial_zncc,
                     const PhotometricAlignmentOptions& o) {
  std::ostringstream why;
  why << std::setprecision(3);
  const double moved = (CameraCentreInWorld(best.cam_from_world) - CameraCentreInWorld(start)).norm();
  const double turned_deg = best.cam_from_world.rotation.angularDistance(start.rotation) * 180 / M_PI;
  if (best.zncc < initial_zncc + o.min_zncc_gain)
    why << "the ZNCC rose from " << initial_zncc << " to " << best.zncc << " only (min_zncc_gain " << o.min_zncc_gain
        << ")";
  else if (best.zncc < o.min_final_zncc)
    why << "the final ZNCC " << best.zncc << " is below min_final_zncc " << o.min_final_zncc;
  else if (moved > o.max_translation)
    why << "the camera moved " << moved << " m from the start (max_translation " << o.max_translation << ")";
  else if (turned_deg > o.max_rotation_deg)
    why << "the camera turned " << turned_deg << " deg from the start (max_rotation_deg " << o.max_rotation_deg
        << ")";
  return why.str();
}

}  // namespace

PhotometricAlignmentSummary AlignPhotometric(MapRenderer& map_renderer, const SplatModel& full_map,
                                             const PinholeCamera& camera, const Image& query,
                                             const Rigid3d& start_cam_from_world,
                                             const PhotometricAlignmentOptions& options) {
  if (std::string e = options.Validate(); !e.empty())
    throw std::invalid_argument("PhotometricAlignmentOptions: " + e);
  if (query.width != camera.width || query.height != camera.height || query.channels < 1)
    throw std::invalid_argument("AlignPhotometric: the query is " + std::to_string(query.width) + "x" +
                                std::to_string(query.height) + ", the camera " + std::to_string(camera.width) +
                                "x" + std::to_string(camera.height));
  const auto start_time = Clock::now();
  PhotometricAlignmentSummary summary;
  summary.cam_from_world = start_cam_from_world;
  const cv::Mat query_grey = localize_internal::GreyFloat(query);
  std::vector<Level> levels;
  for (int width : options.widths) levels.push_back(MakeLevel(camera, query_grey, width, options));
  const auto finish = [&] {
    summary.time_ms = std::chrono::duration<double, std::milli>(Clock::now() - start_time).count();
    return summary;
  };

  const double slack = options.search_translation + 0.05;
  const double margin = (options.search_rotation_deg + 10.0) * M_PI / 180;
  const GaussianCloud map =
      GaussiansNearView(map_renderer, full_map, camera, start_cam_from_world, margin, slack, options.render);
  Renderer& renderer = map_renderer.renderer();
  summary.num_gaussians = map.size();
  if (map.size() == 0) {
    summary.failure_reason = "no Gaussian of the map lies near the start's view";
    return finish();
  }
  const Linearisation at_start = Linearise(renderer, map, levels.back(), start_cam_from_world, options, false);
  ++summary.num_renders;
  // -1 where the start pose renders too little: any valid end beats it.
  summary.initial_zncc = at_start.valid ? at_start.zncc : -1.0;

  // The starts: the given pose, then the search candidates best at the
  // coarsest width (stable order on ties: the result is the seed's alone).
  std::vector<Rigid3d> starts = {start_cam_from_world};
  if (options.search_candidates > 0 && options.search_starts > 1) {
    std::vector<std::pair<double, int>> ranked;
    std::vector<Rigid3d> candidates;
    for (int k = 0; k < options.search_candidates; ++k) {
      // The particles' perturbation about the camera centre, its own stream.
      candidates.push_back(PerturbPose(start_cam_from_world, options.search_translation, options.search_rotation_deg,
                                       PerturbationFrame::kCameraCentre, MixSeed(options.seed, k, 0, 0x70686f74)));
      const Linearisation e = Linearise(renderer, map, levels.front(), candidates.back(), options, false);
      ++summary.num_renders;
      if (e.valid) ranked.push_back({-e.zncc, k});
    }
    std::stable_sort(ranked.begin(), ranked.end());
    for (std::size_t k = 0; k < ranked.size() && int(starts.size()) < options.search_starts; ++k)
      starts.push_back(candidates[ranked[k].second]);
  }

  // Every start runs the coarse levels (all but the finest two); the best
  // of them at the last coarse level runs the fine ones.
  const std::size_t coarse = starts.size() > 1 && levels.size() > 2 ? levels.size() - 2 : 0;
  RefineOutcome best;
  best.cam_from_world = start_cam_from_world;
  if (coarse > 0) {
    best.zncc = -2;
    for (const Rigid3d& start : starts) {
      ++summary.num_starts;
      RefineOutcome outcome = RefineFrom(renderer, map, levels, 0, coarse, start, options, &summary);
      if (outcome.zncc > best.zncc) best = std::move(outcome);
    }
  } else {
    summary.num_starts = 1;
  }
  best = RefineFrom(renderer, map, levels, coarse, levels.size(), best.cam_from_world, options, &summary);
  summary.final_zncc = best.zncc;
  if (best.zncc < 0) {
    summary.failure_reason = best.why.empty() ? "no start could be evaluated at the finest width" : best.why;
  } else if (std::string doubt = Distrust(best, start_cam_from_world, summary.initial_zncc, options); !doubt.empty()) {
    summary.failure_reason = doubt;
  } else {
    summary.success = true;
    summary.cam_from_world = best.cam_from_world;
  }
  return finish();
}

}  // namespace ugs
