#include "ugs/gradients/fisher.h"

#include <tbb/task_arena.h>

#include <cstdio>
#include <memory>
#include <stdexcept>

#include "ugs/render/projection.h"
#include "ugs/gradients/projection_jacobian.h"
#include "ugs/gradients/rasterizer_backward.h"

namespace ugs {
namespace {

constexpr const char* kBaseParameterNames[kNumBaseParameters] = {
    "mean_x", "mean_y", "mean_z", "log_scale_0", "log_scale_1", "log_scale_2", "rot_w",
    "rot_x",  "rot_y",  "rot_z",  "opacity_logit", "f_dc_0",   "f_dc_1",      "f_dc_2"};

using Information = Eigen::Matrix<double, kNumViewQuantities, kNumViewQuantities>;

Information Unpack(const double* packed) {
  Information m;
  for (int i = 0; i < kNumViewQuantities; ++i)
    for (int j = i; j < kNumViewQuantities; ++j) m(i, j) = m(j, i) = packed[PackedInformationIndex(i, j)];
  return m;
}

// g^T M g for the column g of the Jacobian, over the rows where it can be
// nonzero (projection_jacobian.h): a mean moves everything but the opacity;
// scales and rotation only the conic; the logit only the opacity; f_dc only
// its own colour.
double QuadraticForm(const Information& m, const ViewJacobian& jac, int column, int first_row, int num_rows) {
  double sum = 0;
  for (int a = first_row; a < first_row + num_rows; ++a) {
    const double ga = jac.base(a, column);
    if (ga == 0.0) continue;
    double row = 0;
    for (int b = first_row; b < first_row + num_rows; ++b) row += m(a, b) * jac.base(b, column);
    sum += ga * row;
  }
  return sum;
}

// Adds one view's diag(G^T M G) for one Gaussian to its row of the result.
void AddViewDiagonal(const Information& m, const ViewJacobian& jac, int num_coefficients, bool include_higher_sh,
                     double* out) {
  for (int k = kParamMeanX; k <= kParamMeanZ; ++k) out[k] += QuadraticForm(m, jac, k, 0, kNumViewQuantities);
  for (int k = kParamLogScale0; k <= kParamRotZ; ++k) out[k] += QuadraticForm(m, jac, k, kViewConicA, 3);
  const double d_opacity = jac.base(kViewOpacity, kParamOpacityLogit);
  out[kParamOpacityLogit] += d_opacity * d_opacity * m(kViewOpacity, kViewOpacity);
  for (int c = 0; c < 3; ++c) {
    const double d_colour = jac.base(kViewRed + c, kParamDcRed + c);
    out[kParamDcRed + c] += d_colour * d_colour * m(kViewRed + c, kViewRed + c);
  }
  if (!include_higher_sh) return;
  // d colour_c / d sh[k][c] = basis_k (0 where the colour is clamped).
  for (int c = 0; c < 3; ++c) {
    if (jac.colour_slope[c] == 0.0) continue;
    double* rest = out + kNumBaseParameters + c * (num_coefficients - 1);
    for (int k = 1; k < jac.num_sh_coefficients; ++k)
      rest[k - 1] += jac.sh_basis[k] * jac.sh_basis[k] * m(kViewRed + c, kViewRed + c);
  }
}

InformationChannels ChannelsOf(FisherOutput output) {
  return {output != FisherOutput::kDepth, output != FisherOutput::kRgb};
}

FisherDiagonal Accumulate(const GaussianCloud& cloud, const std::vector<PosedImage>& views,
                          const FisherOptions& options, const std::function<void(int, int)>& progress) {
  FisherDiagonal fisher;
  fisher.num_gaussians = cloud.size();
  fisher.parameter_names = FisherParameterNames(cloud.sh_degree, options.include_higher_sh);
  fisher.params_per_gaussian = static_cast<int>(fisher.parameter_names.size());
  fisher.values.assign(fisher.num_gaussians * fisher.params_per_gaussian, 0.0);
  const int num_coefficients = cloud.num_sh_coefficients();
  // The views run inside this call's arena: the per-view passes inherit it.
  RenderOptions render = options.render;
  render.num_threads = 0;
  const InformationChannels channels = ChannelsOf(options.output);
  BackwardRenderer renderer;
  for (std::size_t v = 0; v < views.size(); ++v) {
    const PosedImage& view = views[v];
    const ProjectionCamera camera = MakeProjectionCamera(view.camera, view.cam_from_world, render.near_plane);
    // Each Gaussian is visited once per view: its row is written by one task.
    renderer.VisitInformation(cloud, view.camera, view.cam_from_world, render, channels,
                              [&](std::size_t i, const double* packed) {
                                ViewJacobian jac;
                                ComputeViewJacobian(cloud, i, camera, render, /*with_pose=*/false, &jac);
                                AddViewDiagonal(Unpack(packed), jac, num_coefficients, options.include_higher_sh,
                                                &fisher.values[i * fisher.params_per_gaussian]);
                              });
    fisher.num_views = static_cast<int>(v + 1);
    if (progress) progress(fisher.num_views, static_cast<int>(views.size()));
  }
  return fisher;
}

}  // namespace

std::string ValidateFisherRenders(const RenderOptions& render, FisherOutput output) {
  if (std::string error = render.Validate(); !error.empty()) return "render: " + error;
  for (int c = 0; c < 3; ++c)
    if (render.background[c] != 0.0f)
      return "render.background must be black (the Fisher renders' contract), got channel " + std::to_string(c) +
             " = " + std::to_string(render.background[c]);
  if (output != FisherOutput::kRgb && output != FisherOutput::kDepth && output != FisherOutput::kRgbAndDepth)
    return "output is not a FisherOutput value";
  return "";
}

std::string FisherOptions::Validate() const { return ValidateFisherRenders(render, output); }

std::vector<std::string> FisherParameterNames(int sh_degree, bool include_higher_sh) {
  std::vector<std::string> names(std::begin(kBaseParameterNames), std::end(kBaseParameterNames));
  if (include_higher_sh)
    for (int j = 0; j < 3 * (NumShCoefficients(sh_degree) - 1); ++j) names.push_back("f_rest_" + std::to_string(j));
  return names;
}

FisherDiagonal AccumulateFisher(const GaussianCloud& cloud, const std::vector<PosedImage>& views,
                                const FisherOptions& options, const std::function<void(int, int)>& progress) {
  if (std::string error = options.Validate(); !error.empty()) throw std::invalid_argument("FisherOptions: " + error);
  if (std::string error = cloud.Validate(); !error.empty()) throw std::invalid_argument("GaussianCloud: " + error);
  for (std::size_t v = 0; v < views.size(); ++v)
    if (std::string error = views[v].camera.Validate(); !error.empty())
      throw std::invalid_argument("view " + std::to_string(v) + " (" + views[v].name + "): camera: " + error);
  if (options.render.num_threads == 0) return Accumulate(cloud, views, options, progress);
  tbb::task_arena arena(options.render.num_threads);
  return arena.execute([&] { return Accumulate(cloud, views, options, progress); });
}

void WriteFisherCsv(const std::string& path, const FisherDiagonal& fisher) {
  struct Close {
    void operator()(std::FILE* f) const { std::fclose(f); }
  };
  const std::unique_ptr<std::FILE, Close> file(std::fopen(path.c_str(), "w"));
  if (!file) throw std::runtime_error("cannot open " + path + " for writing");
  std::fputs("index", file.get());
  for (const std::string& name : fisher.parameter_names) std::fprintf(file.get(), ",%s", name.c_str());
  std::fputc('\n', file.get());
  for (std::size_t i = 0; i < fisher.num_gaussians; ++i) {
    std::fprintf(file.get(), "%zu", i);
    for (int k = 0; k < fisher.params_per_gaussian; ++k) std::fprintf(file.get(), ",%.9g", fisher.at(i, k));
    std::fputc('\n', file.get());
  }
  if (std::fflush(file.get()) != 0 || std::ferror(file.get())) throw std::runtime_error("cannot write " + path);
}

}  // namespace ugs
