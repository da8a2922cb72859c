#include "ugs/mapper/export.h"

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <stdexcept>

#include "ugs/formats/camera_set.h"
#include "ugs/formats/map_source.h"
#include "ugs/formats/splat_io.h"
#include "ugs/render/spherical_harmonics.h"
#include "ugs/render/view_gaussians.h"

namespace ugs {
namespace {

// Ridge on the SH bands above 0, relative to the number of samples: keeps
// the fit of a Gaussian seen from few directions from ringing (with one view
// a degree-3 fit is underdetermined) while barely biasing a well-seen one.
constexpr double kShRidge = 1e-2;

// Per-element sums over the views, for the merge.
struct ElementSums {
  int max_coefficients = 1;
  std::vector<uint32_t> views_visible;  // views whose prefilter passed the anchor
  std::vector<uint32_t> views_kept;     // views that kept the neural Gaussian
  std::vector<double> opacity;          // sum of alpha over the kept views
  std::vector<double> log_scale;        // 3 per element
  std::vector<double> rotation;         // 4 per element, sign-aligned to the first kept view's
  std::vector<double> normal;           // K(K+1)/2 per element: sum B^T B (upper triangle)
  std::vector<double> rhs;              // 3K per element: sum B^T (rgb - 0.5)
  std::vector<double> y2;               // sum |rgb - 0.5|^2, for the fit residual
};

int Coefficients(int degree) { return (degree + 1) * (degree + 1); }
int Packed(int k) { return k * (k + 1) / 2; }

float Sigmoid(float x) { return 1.0f / (1.0f + std::exp(-x)); }

void AddView(const ScaffoldGsModel& model, const ViewGaussians& view, const std::vector<uint32_t>& visible,
             const Eigen::Vector3d& centre, int degree, ElementSums* sums) {
  const std::size_t k = model.config.n_offsets;
  for (uint32_t a : visible)
    for (std::size_t j = 0; j < k; ++j) ++sums->views_visible[a * k + j];
  const GaussianCloud& cloud = view.cloud();
  const int K = Coefficients(degree), P = Packed(K);
  // Each element appears once per view: parallel over them is race-free.
  tbb::parallel_for(std::size_t(0), cloud.size(), [&](std::size_t i) {
    const std::size_t e = view.element(i);
    const uint32_t first = sums->views_kept[e]++;
    sums->opacity[e] += Sigmoid(cloud.opacity_logits[i]);
    for (int c = 0; c < 3; ++c) sums->log_scale[3 * e + c] += cloud.log_scales[3 * i + c];
    Eigen::Vector4d q(cloud.rotations[4 * i], cloud.rotations[4 * i + 1], cloud.rotations[4 * i + 2],
                      cloud.rotations[4 * i + 3]);
    q.normalize();
    Eigen::Map<Eigen::Vector4d> sum(&sums->rotation[4 * e]);
    if (first > 0 && q.dot(sum) < 0) q = -q;
    sum += q;
    // The colour as rendered from here: 0.5 + C0 f_dc (SH degree 0).
    float dir[3];
    Eigen::Vector3d d = Eigen::Vector3d(cloud.means[3 * i], cloud.means[3 * i + 1], cloud.means[3 * i + 2]) - centre;
    d.normalize();
    for (int c = 0; c < 3; ++c) dir[c] = float(d[c]);
    float basis[16];
    EvaluateShBasis(degree, dir, basis);
    double* normal = &sums->normal[std::size_t(P) * e];
    for (int r = 0, at = 0; r < K; ++r)
      for (int s = r; s < K; ++s) normal[at++] += double(basis[r]) * basis[s];
    for (int c = 0; c < 3; ++c) {
      const double y = kShC0 * cloud.sh[3 * i + c];  // rgb - 0.5
      for (int r = 0; r < K; ++r) sums->rhs[std::size_t(3 * K) * e + 3 * r + c] += basis[r] * y;
      sums->y2[e] += y * y;
    }
  });
}

// Least-squares SH coefficients from the sums (ridge on bands above 0);
// adds the fit's squared residual to *residual.
void FitColour(const ElementSums& sums, std::size_t e, int degree, float* sh, double* residual) {
  const int K = Coefficients(degree);
  Eigen::MatrixXd a(K, K);
  const double* normal = &sums.normal[std::size_t(Packed(K)) * e];
  for (int r = 0, at = 0; r < K; ++r)
    for (int s = r; s < K; ++s, ++at) a(r, s) = a(s, r) = normal[at];
  const Eigen::MatrixXd gram = a;
  const double ridge = kShRidge * sums.views_kept[e];
  for (int r = 1; r < K; ++r) a(r, r) += ridge;
  Eigen::MatrixXd b(K, 3);
  for (int r = 0; r < K; ++r)
    for (int c = 0; c < 3; ++c) b(r, c) = sums.rhs[std::size_t(3 * K) * e + 3 * r + c];
  const Eigen::MatrixXd x = a.ldlt().solve(b);
  for (int r = 0; r < K; ++r)
    for (int c = 0; c < 3; ++c) sh[3 * r + c] = float(x(r, c));
  // |Bx - y|^2 = x^T G x - 2 x^T B^T y + y^T y, summed over the channels.
  *residual += std::max(0.0, (x.transpose() * gram * x).trace() - 2 * (x.transpose() * b).trace() + sums.y2[e]);
}

ElementSums MakeSums(const ScaffoldGsModel& model, int degree) {
  const std::size_t n = model.num_neural_gaussians();
  const int K = Coefficients(degree);
  ElementSums sums;
  sums.views_visible.assign(n, 0);
  sums.views_kept.assign(n, 0);
  sums.opacity.assign(n, 0.0);
  sums.log_scale.assign(3 * n, 0.0);
  sums.rotation.assign(4 * n, 0.0);
  sums.normal.assign(std::size_t(Packed(K)) * n, 0.0);
  sums.rhs.assign(std::size_t(3 * K) * n, 0.0);
  sums.y2.assign(n, 0.0);
  return sums;
}

}  // namespace

MergedScaffoldExport MergeScaffoldViews(const ScaffoldGsModel& model, const std::vector<PosedImage>& views,
                                        int sh_degree, const ScaffoldDecodeOptions& decode,
                                        const std::function<void(int, int)>& progress) {
  if (sh_degree < 0 || sh_degree > 3) throw std::invalid_argument("sh_degree must be in 0..3");
  ElementSums sums = MakeSums(model, sh_degree);
  ViewGaussians view;
  const SplatModel wrapped = model;  // ViewGaussians takes a SplatModel
  for (std::size_t v = 0; v < views.size(); ++v) {
    const PinholeCamera camera = views[v].camera.WithoutDistortion();
    view.Update(wrapped, camera, views[v].cam_from_world, decode);
    const std::vector<uint32_t> visible = PrefilterAnchors(model, camera, views[v].cam_from_world, decode.near_plane);
    AddView(model, view, visible, CameraCentreInWorld(views[v].cam_from_world), sh_degree, &sums);
    if (progress) progress(int(v + 1), int(views.size()));
  }

  MergedScaffoldExport out;
  const std::size_t k = model.config.n_offsets;
  for (std::size_t e = 0; e < sums.views_kept.size(); ++e)
    if (sums.views_kept[e] > 0) out.element_index.push_back(uint32_t(e));
  GaussianCloud& cloud = out.cloud;
  cloud.sh_degree = sh_degree;
  cloud.resize(out.element_index.size());
  const int K = Coefficients(sh_degree);
  double residual = 0, samples = 0, views_kept = 0;
  for (std::size_t i = 0; i < out.element_index.size(); ++i) {
    const std::size_t e = out.element_index[i], a = e / k;
    const double kept = sums.views_kept[e];
    for (int c = 0; c < 3; ++c) {
      cloud.means[3 * i + c] = model.anchors[3 * a + c] + model.offsets[3 * e + c] * std::exp(model.scalings[6 * a + c]);
      cloud.log_scales[3 * i + c] = float(sums.log_scale[3 * e + c] / kept);
    }
    Eigen::Vector4d q = Eigen::Map<const Eigen::Vector4d>(&sums.rotation[4 * e]);
    if (!(q.norm() > 1e-12)) q = Eigen::Vector4d(1, 0, 0, 0);  // opposite views cancelled out: any rotation
    q.normalize();
    for (int c = 0; c < 4; ++c) cloud.rotations[4 * i + c] = float(q[c]);
    // Views that see the anchor but mask this Gaussian out count as 0.
    const double visible = std::max<double>(sums.views_visible[e], kept);
    const double opacity = std::clamp(sums.opacity[e] / visible, 1e-6, 1.0 - 1e-6);
    cloud.opacity_logits[i] = float(std::log(opacity / (1.0 - opacity)));
    FitColour(sums, e, sh_degree, &cloud.sh[std::size_t(3 * K) * i], &residual);
    samples += 3 * kept;
    views_kept += kept;
  }
  if (!out.element_index.empty()) {
    out.mean_views_per_gaussian = views_kept / double(out.element_index.size());
    out.colour_fit_rms = std::sqrt(residual / samples);
  }
  return out;
}

std::string ExportOptions::Validate() const {
  if (map_path.empty()) return "--map is required";
  if (output_path.empty()) return "--out is required";
  if (!camera_path.empty() && !cameras_path.empty()) return "--camera and --cameras exclude each other";
  if (sh_degree < 0 || sh_degree > 3) return "--sh-degree must be in 0..3, got " + std::to_string(sh_degree);
  if (sh_degree > 0 && cameras_path.empty())
    return "--sh-degree " + std::to_string(sh_degree) + " needs --cameras: SH are fitted over several views";
  if (!(near_plane > 0) || !std::isfinite(near_plane)) return "--near must be > 0, got " + std::to_string(near_plane);
  if (num_threads < 0) return "--threads must be >= 0, got " + std::to_string(num_threads);
  if (scaffold_iteration < -1) return "--iteration must be an iteration number, got " + std::to_string(scaffold_iteration);
  if (color_by != "map" && color_by != "uncertainty")
    return "--color-by must be map or uncertainty, got \"" + color_by + "\"";
  if (color_by == "uncertainty" && sh_degree > 0)
    return "--sh-degree " + std::to_string(sh_degree) + " and --color-by uncertainty exclude each other (its colours are "
           "flat: SH degree 0)";
  if (std::string e = colours.Validate(); !e.empty()) return e;
  return "";
}

ExportReport Export(const ExportOptions& options, const std::function<void(int, int)>& progress) {
  if (const std::string error = options.Validate(); !error.empty()) throw std::invalid_argument(error);
  const auto start = std::chrono::steady_clock::now();
  ExportReport report;
  // The views first: they are small, so a typo fails before a large map is read.
  std::vector<PosedImage> views;
  if (!options.camera_path.empty()) {
    const CameraJson camera = ReadCameraJson(options.camera_path);
    PosedImage view;
    view.name = options.camera_path;
    view.camera = camera.camera;
    view.cam_from_world = camera.cam_from_world;
    views.push_back(view);
  } else if (!options.cameras_path.empty()) {
    views = ReadCameraSet(options.cameras_path).images;
    if (views.empty()) throw std::invalid_argument(options.cameras_path + ": the camera set has no views");
  }
  MapSourceOptions source_options;
  source_options.scaffold_iteration = options.scaffold_iteration;
  const UncertaintyMap map = ReadMapSource(options.map_path, source_options);
  report.model = SplatModelKindName(KindOf(map.model));
  report.num_elements = NumElements(map.model);
  const bool by_uncertainty = options.color_by == "uncertainty";
  if (by_uncertainty && map.uncertainty.empty()) {
    throw std::invalid_argument(options.map_path +
                                ": the map holds no baked uncertainty to colour by (bake it first: ugs-map bake)");
  }

  GaussianCloud cloud;
  // Per exported Gaussian, the map element it comes from (--color-by).
  std::vector<float> uncertainty, information;
  const auto gather = [&](const auto& element_of, std::size_t n) {
    if (!by_uncertainty) return;
    uncertainty.resize(n);
    information.resize(map.information.empty() ? 0 : n);
    for (std::size_t i = 0; i < n; ++i) {
      uncertainty[i] = map.uncertainty[element_of(i)];
      if (!map.information.empty()) information[i] = map.information[element_of(i)];
    }
  };
  if (const auto* explicit_cloud = std::get_if<GaussianCloud>(&map.model)) {
    if (!views.empty()) report.notes.push_back("explicit Gaussians are written as they are; the cameras are not used");
    cloud = *explicit_cloud;
    gather([](std::size_t i) { return i; }, cloud.size());
  } else {
    const ScaffoldGsModel& model = std::get<ScaffoldGsModel>(map.model);
    if (views.empty())
      throw std::invalid_argument(options.map_path +
                                  ": a Scaffold-GS map decodes per view: give --camera (one view) or --cameras (merged)");
    ScaffoldDecodeOptions decode;
    decode.near_plane = options.near_plane;
    decode.num_threads = options.num_threads;
    tbb::task_arena arena(options.num_threads > 0 ? options.num_threads : tbb::task_arena::automatic);
    arena.execute([&] {
      if (!options.camera_path.empty()) {
        ViewGaussians view;
        view.Update(map.model, views[0].camera.WithoutDistortion(), views[0].cam_from_world, decode);
        cloud = view.cloud();
        gather([&](std::size_t i) { return view.element(i); }, cloud.size());
        report.mean_views_per_gaussian = 1;
        if (!views[0].camera.distortion.IsZero())
          report.notes.push_back("the camera's distortion is ignored: decoded for the undistorted camera");
      } else {
        MergedScaffoldExport merged = MergeScaffoldViews(model, views, options.sh_degree, decode, progress);
        cloud = std::move(merged.cloud);
        gather([&](std::size_t i) { return merged.element_index[i]; }, cloud.size());
        report.mean_views_per_gaussian = merged.mean_views_per_gaussian;
        report.colour_fit_rms = merged.colour_fit_rms;
      }
    });
    report.num_views = int(views.size());
  }
  if (by_uncertainty) {
    std::vector<float> rgb;
    report.colour_scale = ColourByUncertainty(uncertainty, information, options.colours, &rgb);
    // Flat colours: SH degree 0, DC = (rgb - 0.5) / C0 (3DGS's colour).
    cloud.sh_degree = 0;
    cloud.sh.resize(3 * cloud.size());
    for (std::size_t k = 0; k < rgb.size(); ++k) cloud.sh[k] = float((rgb[k] - 0.5) / kShC0);
  }
  report.sh_degree = cloud.sh_degree;
  report.num_gaussians = cloud.size();
  WriteInriaPly(options.output_path, cloud);
  if (report.colour_scale) WriteUncertaintyColourScale(options.output_path, *report.colour_scale);
  report.file_bytes = std::filesystem::file_size(options.output_path);
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return report;
}

std::string DescribeExportReport(const ExportOptions& options, const ExportReport& report) {
  char text[768];
  if (report.model == SplatModelKindName(SplatModelKind::kScaffoldGs)) {
    std::snprintf(text, sizeof(text),
                  "exported %zu Gaussians (SH degree %d) decoded from %zu neural Gaussians over %d view%s "
                  "(%.1f views each; colour fit RMS %.4f) in %.1f s -> %s (%.1f MB)",
                  report.num_gaussians, report.sh_degree, report.num_elements, report.num_views,
                  report.num_views == 1 ? "" : "s", report.mean_views_per_gaussian, report.colour_fit_rms,
                  report.seconds, options.output_path.c_str(), report.file_bytes / 1e6);
  } else {
    std::snprintf(text, sizeof(text), "exported %zu Gaussians (SH degree %d) in %.1f s -> %s (%.1f MB)",
                  report.num_gaussians, report.sh_degree, report.seconds, options.output_path.c_str(),
                  report.file_bytes / 1e6);
  }
  std::string out = text;
  if (const auto& s = report.colour_scale) {
    std::snprintf(text, sizeof(text),
                  "; coloured by uncertainty (%s, %.3g to %.3g; %zu below, %zu above, %zu unconstrained in red), "
                  "scale in %s and %s",
                  s->colour_map.c_str(), std::pow(10.0, s->log10_min), std::pow(10.0, s->log10_max), s->num_below,
                  s->num_above, s->num_unconstrained, UncertaintyScaleJsonPath(options.output_path).c_str(),
                  UncertaintyScalePngPath(options.output_path).c_str());
    out += text;
  }
  return out;
}

}  // namespace ugs
