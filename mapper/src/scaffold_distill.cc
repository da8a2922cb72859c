// The distiller's fit and evaluation (scaffold_distill.h): per iteration one
// view, decoded with its intermediates; the attribute loss of its visible
// members (and spare slots) as gradients w.r.t. the decoded cloud and the
// opacity pre-activations; the decoder's backward pass; dense Adam steps.
#include "ugs/mapper/scaffold_distill.h"

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "scaffold_distill_internal.h"
#include "ugs/gradients/adam.h"
#include "ugs/gradients/scaffold_backward.h"
#include "ugs/mapper/counter_random.h"
#include "ugs/mapper/view_sampler.h"
#include "ugs/render/internal/scaffold_decode.h"
#include "ugs/render/spherical_harmonics.h"
#include "ugs/render/view_gaussians.h"

namespace ugs {
namespace {

using Clock = std::chrono::steady_clock;
using render_internal::kScaffoldChunkAnchors;
using render_internal::ScaffoldViewActivations;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// Scaffold-GS's features start at 0; a little spread lets the anchors'
// first gradients differ beyond their view directions.
constexpr double kFeatureInitSigma = 0.3;

// What the members are fitted to, per target Gaussian.
struct MemberTargets {
  const GaussianCloud* cloud = nullptr;
  int sh_degree = 0;
  std::vector<float> opacity;   // sigmoid(logit)
  std::vector<float> rotation;  // normalised quaternion (w x y z)
};

MemberTargets MakeMemberTargets(const GaussianCloud& target, const RenderOptions& render) {
  MemberTargets t;
  t.cloud = &target;
  t.sh_degree = render.sh_degree < 0 ? target.sh_degree : std::min(render.sh_degree, target.sh_degree);
  t.opacity.resize(target.size());
  t.rotation.resize(4 * target.size());
  for (std::size_t i = 0; i < target.size(); ++i) {
    t.opacity[i] = 1.0f / (1.0f + std::exp(-target.opacity_logits[i]));
    const float* q = &target.rotations[4 * i];
    const float norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    for (int c = 0; c < 4; ++c) t.rotation[4 * i + c] = norm > 0.0f ? q[c] / norm : (c == 0 ? 1.0f : 0.0f);
  }
  return t;
}

// The target's colour of Gaussian m as it renders from a camera at centre.
void TargetColour(const MemberTargets& t, std::size_t m, const float centre[3], float rgb[3]) {
  const float* p = &t.cloud->means[3 * m];
  float dir[3] = {p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]};
  const float norm = std::sqrt(dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]);
  for (float& d : dir) d = norm > 0.0f ? d / norm : 0.0f;
  EvaluateShColour(&t.cloud->sh[m * t.cloud->num_sh_coefficients() * 3], t.sh_degree, dir, rgb);
}

// The rotation error up to the ellipsoid's symmetries: q and -q, and the
// half turns about its own axes (q * i, q * j, q * k), which map it onto
// itself with its scales. The four form an orthonormal basis of R^4, so the
// closest is the one with the largest |dot|. Returns 1 - dot^2 and, when
// grad is given, its gradient w.r.t. the unnormalised r.
double RotationError(const float* r, const float* q, float* grad, double* angle_deg) {
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  const double symmetric[4][4] = {{w, x, y, z}, {-x, w, z, -y}, {-y, -z, w, x}, {-z, y, -x, w}};
  const double norm = std::sqrt(double(r[0]) * r[0] + double(r[1]) * r[1] + double(r[2]) * r[2] + double(r[3]) * r[3]);
  if (!(norm > 0.0)) {
    if (grad) std::fill(grad, grad + 4, 0.0f);
    if (angle_deg) *angle_deg = 180.0;
    return 1.0;
  }
  const double hat[4] = {r[0] / norm, r[1] / norm, r[2] / norm, r[3] / norm};
  int best = 0;
  double best_dot = 0;
  for (int s = 0; s < 4; ++s) {
    double dot = 0;
    for (int c = 0; c < 4; ++c) dot += hat[c] * symmetric[s][c];
    if (std::abs(dot) > std::abs(best_dot)) best = s, best_dot = dot;
  }
  if (angle_deg) *angle_deg = 2.0 * std::acos(std::min(1.0, std::abs(best_dot))) * 180.0 / 3.14159265358979323846;
  if (grad) {
    // d(1 - d^2)/d hat = -2 d u; through hat = r / |r|: (I - hat hat^T) / |r|.
    double g_hat[4], along = 0;
    for (int c = 0; c < 4; ++c) along += (g_hat[c] = -2.0 * best_dot * symmetric[best][c]) * hat[c];
    for (int c = 0; c < 4; ++c) grad[c] = static_cast<float>((g_hat[c] - along * hat[c]) / norm);
  }
  return 1.0 - best_dot * best_dot;
}

// The inputs of one view's loss.
struct LossContext {
  const ScaffoldDistillOptions* options;
  const distill_internal::AnchorLayout* layout;
  const MemberTargets* targets;
  const ScaffoldViewActivations* act;
  const GaussianCloud* cloud;
  float centre[3];
  double inverse_count;  // 1 / the visible members
};

struct ViewLoss {
  GaussianGradients cloud;         // log_scales, rotations, sh; means and opacity_logits empty (zero)
  std::vector<float> opacity_pre;  // Nv k
  std::vector<double> chunk_loss;
};

// Opacity terms of every slot of visible anchor v: members towards their
// target opacity (and above the margin, where tanh's slope vanishes), spare
// slots below -margin. Returns the loss.
double OpacityTerms(const LossContext& ctx, std::size_t v, float* d_pre) {
  const ScaffoldDistillOptions& o = *ctx.options;
  const ScaffoldViewActivations& act = *ctx.act;
  const std::size_t k = act.n_offsets, a = act.visible[v];
  const double margin = o.mask_margin, scale = ctx.inverse_count;
  double loss = 0;
  for (std::size_t j = 0; j < k; ++j) {
    const double z = act.opacity_pre[v * k + j];
    const int32_t m = ctx.layout->members[a * k + j];
    double dz = 0;
    if (m < 0) {
      if (z > -margin) {
        loss += o.mask_weight * (z + margin) * (z + margin);
        dz = 2.0 * o.mask_weight * (z + margin);
      }
    } else {
      const double t = std::tanh(z), error = t - ctx.targets->opacity[m];
      loss += o.opacity_weight * error * error;
      dz = 2.0 * o.opacity_weight * error * (1.0 - t * t);
      if (z < margin) {
        loss += o.opacity_weight * (z - margin) * (z - margin);
        dz += 2.0 * o.opacity_weight * (z - margin);
      }
    }
    d_pre[v * k + j] = static_cast<float>(dz * scale);
  }
  return loss * scale;
}

// Log-scale, rotation and colour terms of decoded Gaussian i (a member).
double AttributeTerms(const LossContext& ctx, std::size_t i, std::size_t m, ViewLoss* out) {
  const ScaffoldDistillOptions& o = *ctx.options;
  const GaussianCloud& cloud = *ctx.cloud;
  const GaussianCloud& target = *ctx.targets->cloud;
  const double scale = ctx.inverse_count, c0 = kShC0;
  double loss = 0;
  float rgb[3];
  TargetColour(*ctx.targets, m, ctx.centre, rgb);
  for (int c = 0; c < 3; ++c) {
    const double ls = double(cloud.log_scales[3 * i + c]) - target.log_scales[3 * m + c];
    loss += o.log_scale_weight * ls * ls;
    out->cloud.log_scales[3 * i + c] = static_cast<float>(2.0 * o.log_scale_weight * ls * scale);
    const double colour = 0.5 + c0 * cloud.sh[3 * i + c] - rgb[c];
    loss += o.colour_weight * colour * colour;
    out->cloud.sh[3 * i + c] = static_cast<float>(2.0 * o.colour_weight * colour * c0 * scale);
  }
  float grad[4];
  loss += o.rotation_weight * RotationError(&cloud.rotations[4 * i], &ctx.targets->rotation[4 * m], grad, nullptr);
  for (int c = 0; c < 4; ++c) out->cloud.rotations[4 * i + c] = static_cast<float>(o.rotation_weight * grad[c] * scale);
  return loss * scale;
}

// The view's loss and its gradients, over fixed chunks of visible anchors
// (chunk sums reduced in order: the same for any thread count).
double ViewLossAndGradients(LossContext ctx, ViewLoss* out) {
  const ScaffoldViewActivations& act = *ctx.act;
  const std::size_t k = act.n_offsets, nv = act.num_visible(), m = act.kept_slots.size();
  std::size_t members = 0;
  for (std::size_t v = 0; v < nv; ++v)
    for (std::size_t j = 0; j < k; ++j) members += ctx.layout->members[act.visible[v] * k + j] >= 0;
  ctx.inverse_count = 1.0 / double(std::max<std::size_t>(members, 1));
  out->cloud.log_scales.assign(3 * m, 0.0f);
  out->cloud.rotations.assign(4 * m, 0.0f);
  out->cloud.sh.assign(3 * m, 0.0f);
  out->opacity_pre.assign(nv * k, 0.0f);
  const std::size_t chunks = (nv + kScaffoldChunkAnchors - 1) / kScaffoldChunkAnchors;
  out->chunk_loss.assign(chunks, 0.0);
  tbb::parallel_for(std::size_t{0}, chunks, [&](std::size_t c) {
    const std::size_t v0 = c * kScaffoldChunkAnchors, v1 = std::min(nv, v0 + kScaffoldChunkAnchors);
    double loss = 0;
    for (std::size_t v = v0; v < v1; ++v) loss += OpacityTerms(ctx, v, out->opacity_pre.data());
    auto it = std::lower_bound(act.kept_slots.begin(), act.kept_slots.end(), static_cast<uint32_t>(v0 * k));
    for (; it != act.kept_slots.end() && *it < v1 * k; ++it) {
      const std::size_t slot = *it, i = static_cast<std::size_t>(it - act.kept_slots.begin());
      const int32_t member = ctx.layout->members[act.visible[slot / k] * k + slot % k];
      if (member >= 0) loss += AttributeTerms(ctx, i, static_cast<std::size_t>(member), out);
    }
    out->chunk_loss[c] = loss;
  });
  double total = 0;
  for (double loss : out->chunk_loss) total += loss;
  return total;
}

// One Adam group (a PyTorch parameter group): its values, gradients, rates.
struct ParameterGroup {
  std::vector<float>* values;
  const std::vector<float>* gradients;
  double lr_initial, lr_final;
  Adam adam;
};

void AddMlpGroups(TwoLayerMlp* mlp, const TwoLayerMlp& grads, double lr0, double lr1,
                  std::vector<ParameterGroup>* groups) {
  const AdamOptions adam{0.9, 0.999, kScaffoldAdamEps};
  for (auto [values, gradients] : {std::pair{&mlp->hidden.weight, &grads.hidden.weight},
                                   std::pair{&mlp->hidden.bias, &grads.hidden.bias},
                                   std::pair{&mlp->output.weight, &grads.output.weight},
                                   std::pair{&mlp->output.bias, &grads.output.bias}})
    groups->push_back({values, gradients, lr0, lr1, Adam(values->size(), adam)});
}

// Features, scalings (only [3:6] get gradients: the means have none, so
// s[0:3] keep their exact values), the MLPs and the embedding. Offsets and
// anchors are not trained.
std::vector<ParameterGroup> MakeGroups(ScaffoldGsModel* model, const ScaffoldGradients& grads,
                                       const ScaffoldDistillOptions& o) {
  const AdamOptions adam{0.9, 0.999, kScaffoldAdamEps};
  std::vector<ParameterGroup> groups;
  groups.push_back({&model->features, &grads.features, o.feature_lr, o.feature_lr_final,
                    Adam(model->features.size(), adam)});
  groups.push_back({&model->scalings, &grads.scalings, o.scaling_lr, o.scaling_lr_final,
                    Adam(model->scalings.size(), adam)});
  AddMlpGroups(&model->opacity_mlp, grads.opacity_mlp, o.mlp_lr, o.mlp_lr_final, &groups);
  AddMlpGroups(&model->cov_mlp, grads.cov_mlp, o.mlp_lr, o.mlp_lr_final, &groups);
  AddMlpGroups(&model->color_mlp, grads.color_mlp, o.mlp_lr, o.mlp_lr_final, &groups);
  if (model->config.use_feat_bank)
    AddMlpGroups(&model->feature_bank_mlp, grads.feature_bank_mlp, o.mlp_lr, o.mlp_lr_final, &groups);
  if (model->config.appearance_dim > 0)
    groups.push_back({&model->appearance_embedding, &grads.appearance_embedding, o.appearance_lr,
                      o.appearance_lr_final, Adam(model->appearance_embedding.size(), adam)});
  return groups;
}

// Scaffold-GS's exponential schedule: log-linear from lr0 to lr1.
double LearningRate(double lr0, double lr1, int iteration, int iterations) {
  const double t = std::clamp(double(iteration) / std::max(iterations, 1), 0.0, 1.0);
  return std::exp((1.0 - t) * std::log(lr0) + t * std::log(lr1));
}

void CameraCentre(const Rigid3d& cam_from_world, float centre[3]) {
  const Eigen::Vector3d c = CameraCentreInWorld(cam_from_world);
  for (int i = 0; i < 3; ++i) centre[i] = static_cast<float>(c[i]);
}

ScaffoldDecodeOptions DecodeOptions(const ScaffoldDistillOptions& o, int appearance_index) {
  RenderOptions render = o.render;
  render.num_threads = 0;  // the caller's arena
  ScaffoldDecodeOptions decode = DecodeOptionsFor(render);
  decode.appearance_index = o.config.appearance_dim > 0 ? appearance_index : -1;
  return decode;
}

// The fit: returns the mean loss over the last tenth of the iterations.
double Fit(const distill_internal::AnchorLayout& layout, const MemberTargets& targets,
           const std::vector<PosedImage>& views, const ScaffoldDistillOptions& o, ScaffoldGsModel* model) {
  ScaffoldGradients grads;
  grads.Reset(*model);
  std::vector<ParameterGroup> groups = MakeGroups(model, grads, o);
  render_internal::ScaffoldDecodeWorkspace workspace;
  ScaffoldViewActivations act;
  GaussianCloud cloud;
  ScaffoldBackward backward;
  ViewLoss loss;
  ViewSampler sampler(views.size(), o.seed);
  const int tail_start = o.iterations - std::max(1, o.iterations / 10);
  double tail_loss = 0;
  for (int it = 0; it < o.iterations; ++it) {
    const int v = sampler.Next();
    const ScaffoldDecodeOptions decode = DecodeOptions(o, v);
    render_internal::DecodeScaffoldView(*model, views[v].camera, views[v].cam_from_world, decode, &workspace, &act,
                                        &cloud, nullptr);
    LossContext ctx{&o, &layout, &targets, &act, &cloud, {}, 1.0};
    CameraCentre(views[v].cam_from_world, ctx.centre);
    const double value = ViewLossAndGradients(ctx, &loss);
    if (it >= tail_start) tail_loss += value;
    grads.SetZero();
    backward.Accumulate(*model, act, loss.cloud, loss.opacity_pre, {decode.appearance_index, 0}, &grads);
    for (ParameterGroup& group : groups)
      group.adam.Step(*group.values, *group.gradients, LearningRate(group.lr_initial, group.lr_final, it, o.iterations));
  }
  return o.iterations > 0 ? tail_loss / (o.iterations - tail_start) : 0.0;
}

double Psnr(const RenderResult& a, const RenderResult& b) {
  double sum = 0;
  for (std::size_t e = 0; e < a.rgb.size(); ++e) {
    const double d = double(a.rgb[e]) - b.rgb[e];
    sum += d * d;
  }
  const double mse = sum / double(std::max<std::size_t>(a.rgb.size(), 1));
  return mse > 0 ? std::min(100.0, -10.0 * std::log10(mse)) : 100.0;
}

void Summarise(ScaffoldRenderComparison* c) {
  c->num_views = static_cast<int>(c->psnr.size());
  if (c->psnr.empty()) return;
  double sum = 0;
  c->psnr_min = std::numeric_limits<double>::infinity();
  c->psnr_max = -std::numeric_limits<double>::infinity();
  for (double p : c->psnr) {
    sum += p;
    c->psnr_min = std::min(c->psnr_min, p);
    c->psnr_max = std::max(c->psnr_max, p);
  }
  c->psnr_mean = sum / double(c->psnr.size());
}

// Errors over (view, member) pairs at the evaluation views.
struct ErrorSums {
  std::size_t members = 0, kept = 0, masked = 0, spare_kept = 0;
  double opacity = 0, log_scale = 0, colour = 0;
  std::vector<float> angles;
};

void AddViewErrors(const distill_internal::AnchorLayout& layout, const MemberTargets& targets,
                   const ScaffoldViewActivations& act, const GaussianCloud& cloud, const float centre[3],
                   ErrorSums* sums) {
  const std::size_t k = act.n_offsets;
  const GaussianCloud& target = *targets.cloud;
  for (std::size_t v = 0; v < act.num_visible(); ++v) {
    for (std::size_t j = 0; j < k; ++j) {
      const int32_t m = layout.members[act.visible[v] * k + j];
      const bool kept = act.kept[v * k + j] != 0;
      if (m < 0) {
        sums->spare_kept += kept;
        continue;
      }
      ++sums->members;
      // A kept member renders tanh(z) (the decoder's logit and the renderer's sigmoid cancel).
      sums->opacity += std::abs((kept ? std::tanh(double(act.opacity_pre[v * k + j])) : 0.0) - targets.opacity[m]);
      sums->masked += !kept;
    }
  }
  for (std::size_t i = 0; i < act.kept_slots.size(); ++i) {
    const std::size_t slot = act.kept_slots[i];
    const int32_t m = layout.members[act.visible[slot / k] * k + slot % k];
    if (m < 0) continue;
    ++sums->kept;
    float rgb[3];
    TargetColour(targets, m, centre, rgb);
    for (int c = 0; c < 3; ++c) {
      const double ls = double(cloud.log_scales[3 * i + c]) - target.log_scales[3 * m + c];
      const double colour = 0.5 + kShC0 * cloud.sh[3 * i + c] - rgb[c];
      sums->log_scale += ls * ls;
      sums->colour += colour * colour;
    }
    double angle = 0;
    RotationError(&cloud.rotations[4 * i], &targets.rotation[4 * m], nullptr, &angle);
    sums->angles.push_back(static_cast<float>(angle));
  }
}

double Quantile(std::vector<float> values, double q) {
  if (values.empty()) return 0.0;
  const std::size_t at = std::min(values.size() - 1, static_cast<std::size_t>(q * double(values.size())));
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(at), values.end());
  return values[at];
}

void Evaluate(const distill_internal::AnchorLayout& layout, const MemberTargets& targets,
              const std::vector<PosedImage>& views, const ScaffoldDistillOptions& o, const ScaffoldGsModel& model,
              ScaffoldDistillReport* report) {
  if (o.evaluation_stride <= 0) return;
  const auto start = Clock::now();
  render_internal::ScaffoldDecodeWorkspace workspace;
  ScaffoldViewActivations act;
  GaussianCloud cloud;
  Renderer renderer;
  RenderResult fitted, reference;
  RenderOptions render = o.render;
  render.num_threads = 0;
  ErrorSums sums;
  for (std::size_t v = 0; v < views.size(); v += static_cast<std::size_t>(o.evaluation_stride)) {
    const PosedImage& view = views[v];
    render_internal::DecodeScaffoldView(model, view.camera, view.cam_from_world, DecodeOptions(o, -1), &workspace,
                                        &act, &cloud, nullptr);
    float centre[3];
    CameraCentre(view.cam_from_world, centre);
    AddViewErrors(layout, targets, act, cloud, centre, &sums);
    renderer.Render(cloud, view.camera, view.cam_from_world, render, {}, &fitted);
    renderer.Render(*targets.cloud, view.camera, view.cam_from_world, render, {}, &reference);
    report->renders.psnr.push_back(Psnr(fitted, reference));
  }
  Summarise(&report->renders);
  report->renders.seconds = SecondsSince(start);
  report->evaluated_members = sums.members;
  report->members_masked = sums.masked;
  report->spare_slots_kept = sums.spare_kept;
  report->opacity_mae = sums.members ? sums.opacity / double(sums.members) : 0.0;
  report->log_scale_rmse = sums.kept ? std::sqrt(sums.log_scale / (3.0 * double(sums.kept))) : 0.0;
  report->colour_rmse = sums.kept ? std::sqrt(sums.colour / (3.0 * double(sums.kept))) : 0.0;
  report->rotation_median_deg = Quantile(sums.angles, 0.5);
  report->rotation_p90_deg = Quantile(sums.angles, 0.9);
  report->evaluate_seconds = SecondsSince(start);
}

void CheckInputs(const GaussianCloud& target, const std::vector<PosedImage>& views,
                 const ScaffoldDistillOptions& options) {
  if (std::string error = options.Validate(); !error.empty())
    throw std::invalid_argument("ScaffoldDistillOptions: " + error);
  if (target.size() == 0) throw std::invalid_argument("DistillScaffold: the target map has no Gaussians.");
  if (std::string error = target.Validate(); !error.empty())
    throw std::invalid_argument("DistillScaffold: the target map: " + error);
  if (views.empty()) throw std::invalid_argument("DistillScaffold: no views to fit at.");
  for (std::size_t v = 0; v < views.size(); ++v)
    if (std::string error = views[v].camera.Validate(); !error.empty())
      throw std::invalid_argument("DistillScaffold: view " + std::to_string(v) + " (" + views[v].name +
                                  "): " + error);
}

ScaffoldGsModel Distill(const GaussianCloud& target, const std::vector<PosedImage>& views,
                        const ScaffoldDistillOptions& options, ScaffoldDistillReport* report) {
  const auto start = Clock::now();
  const int k = options.config.n_offsets;
  const double per_voxel = options.members_per_voxel > 0 ? options.members_per_voxel : 0.4 * k;
  const double voxel =
      options.voxel_size > 0 ? options.voxel_size : distill_internal::ChooseVoxelSize(target, per_voxel);
  const distill_internal::AnchorLayout layout = distill_internal::BuildAnchorLayout(target, voxel, k);
  ScaffoldGsModel model = distill_internal::InitialModel(layout, options.config, static_cast<int>(views.size()),
                                                         options.seed, kFeatureInitSigma);
  const MemberTargets targets = MakeMemberTargets(target, options.render);
  report->num_target_gaussians = target.size();
  report->num_anchors = layout.num_anchors();
  report->voxel_size = voxel;
  report->mean_members = double(target.size()) / double(std::max<std::size_t>(layout.num_anchors(), 1));
  report->num_split_voxels = layout.split_voxels;
  report->means_not_exact = layout.means_not_exact;
  report->max_mean_error = layout.max_mean_error;
  report->build_seconds = SecondsSince(start);

  const auto fit_start = Clock::now();
  report->iterations = options.iterations;
  report->final_loss = Fit(layout, targets, views, options, &model);
  report->fit_seconds = SecondsSince(fit_start);
  Evaluate(layout, targets, views, options, model, report);
  report->total_seconds = SecondsSince(start);
  return model;
}

}  // namespace

std::string ScaffoldDistillOptions::Validate() const {
  if (std::string error = config.Validate(); !error.empty()) return "config: " + error;
  if (!std::isfinite(voxel_size) || voxel_size < 0)
    return "voxel_size must be >= 0 (0: automatic) and finite, got " + std::to_string(voxel_size);
  if (!std::isfinite(members_per_voxel) || members_per_voxel < 0 ||
      (members_per_voxel > 0 && members_per_voxel < 1))
    return "members_per_voxel must be 0 (automatic) or >= 1 and finite, got " + std::to_string(members_per_voxel);
  if (iterations < 0) return "iterations must be >= 0, got " + std::to_string(iterations);
  if (num_threads < 0) return "num_threads must be >= 0, got " + std::to_string(num_threads);
  if (evaluation_stride < 0) return "evaluation_stride must be >= 0, got " + std::to_string(evaluation_stride);
  const std::pair<const char*, double> rates[] = {{"feature_lr", feature_lr},       {"feature_lr_final", feature_lr_final},
                                                  {"scaling_lr", scaling_lr},       {"scaling_lr_final", scaling_lr_final},
                                                  {"mlp_lr", mlp_lr},               {"mlp_lr_final", mlp_lr_final},
                                                  {"appearance_lr", appearance_lr}, {"appearance_lr_final", appearance_lr_final}};
  for (const auto& [name, value] : rates)
    if (!std::isfinite(value) || value <= 0) return std::string(name) + " must be positive and finite, got " +
                                                    std::to_string(value);
  const std::pair<const char*, double> weights[] = {{"colour_weight", colour_weight},       {"opacity_weight", opacity_weight},
                                                    {"log_scale_weight", log_scale_weight}, {"rotation_weight", rotation_weight},
                                                    {"mask_weight", mask_weight},           {"mask_margin", mask_margin}};
  for (const auto& [name, value] : weights)
    if (!std::isfinite(value) || value < 0) return std::string(name) + " must be >= 0 and finite, got " +
                                                   std::to_string(value);
  if (std::string error = render.Validate(); !error.empty()) return "render: " + error;
  if (render.background[0] != 0 || render.background[1] != 0 || render.background[2] != 0)
    return "render.background must be black (decoded maps render on black)";
  return "";
}

ScaffoldGsModel DistillScaffold(const GaussianCloud& target, const std::vector<PosedImage>& views,
                                const ScaffoldDistillOptions& options, ScaffoldDistillReport* report) {
  CheckInputs(target, views, options);
  ScaffoldDistillReport local;
  ScaffoldDistillReport* out = report ? report : &local;
  *out = {};
  ScaffoldGsModel model;
  const auto run = [&] { model = Distill(target, views, options, out); };
  if (options.num_threads == 0) {
    run();
  } else {
    tbb::task_arena arena(options.num_threads);
    arena.execute(run);
  }
  return model;
}

ScaffoldRenderComparison EvaluateScaffoldRenders(const ScaffoldGsModel& model, const GaussianCloud& target,
                                                 const std::vector<PosedImage>& views, const RenderOptions& render) {
  const auto start = Clock::now();
  ScaffoldRenderComparison comparison;
  ScaffoldDecoder decoder;
  Renderer renderer;
  GaussianCloud cloud;
  std::vector<uint32_t> elements;
  RenderResult fitted, reference;
  for (const PosedImage& view : views) {
    decoder.Decode(model, view.camera, view.cam_from_world, DecodeOptionsFor(render), &cloud, &elements);
    renderer.Render(cloud, view.camera, view.cam_from_world, render, {}, &fitted);
    renderer.Render(target, view.camera, view.cam_from_world, render, {}, &reference);
    comparison.psnr.push_back(Psnr(fitted, reference));
  }
  Summarise(&comparison);
  comparison.seconds = SecondsSince(start);
  return comparison;
}

}  // namespace ugs
