// The Scaffold-GS training loop (scaffold_trainer.h).
#include "ugs/training/scaffold_trainer.h"

#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include "anchor_adjust.h"
#include "ugs/gradients/adam.h"
#include "ugs/gradients/photometric_loss.h"
#include "ugs/gradients/rasterizer_backward.h"
#include "ugs/gradients/scaffold_backward.h"
#include "ugs/mapper/view_sampler.h"
#include "ugs/render/internal/scaffold_decode.h"
#include "ugs/render/rasterizer.h"

namespace ugs {
namespace {

using Clock = std::chrono::steady_clock;
using training_internal::AnchorStatistics;

double SecondsSince(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

constexpr double kReferenceIterations = 30000;

// lr(p) = exp((1 - p) ln lr0 + p ln lr1), the reference's exponential schedule.
double LearningRate(double lr0, double lr1, double p) {
  if (lr0 == 0 && lr1 == 0) return 0;
  p = std::clamp(p, 0.0, 1.0);
  return std::exp((1.0 - p) * std::log(lr0) + p * std::log(lr1));
}

// One Adam over one of the reference's parameter groups.
struct ParameterGroup {
  std::vector<float>* values;
  const std::vector<float>* gradients;
  double lr0, lr1;
  std::size_t row;  // floats per anchor for per-anchor groups; 0 for the MLPs
  Adam adam;
};

std::vector<ParameterGroup> MakeGroups(ScaffoldGsModel* model, const ScaffoldGradients& grads,
                                       const ScaffoldTrainOptions& o, double extent) {
  const AdamOptions adam{0.9, 0.999, kScaffoldAdamEps};
  const std::size_t k = model->config.n_offsets, f = model->config.feat_dim;
  std::vector<ParameterGroup> groups;
  const auto add = [&](std::vector<float>* values, const std::vector<float>* gradients, double lr0, double lr1,
                       std::size_t row) {
    groups.push_back({values, gradients, lr0, lr1, row, Adam(values->size(), adam)});
  };
  add(&model->offsets, &grads.offsets, o.offset_lr * extent, o.offset_lr_final * extent, 3 * k);
  add(&model->features, &grads.features, o.feature_lr, o.feature_lr, f);
  add(&model->scalings, &grads.scalings, o.scaling_lr, o.scaling_lr, 6);
  const auto add_mlp = [&](TwoLayerMlp* mlp, const TwoLayerMlp& g, double lr0, double lr1) {
    add(&mlp->hidden.weight, &g.hidden.weight, lr0, lr1, 0);
    add(&mlp->hidden.bias, &g.hidden.bias, lr0, lr1, 0);
    add(&mlp->output.weight, &g.output.weight, lr0, lr1, 0);
    add(&mlp->output.bias, &g.output.bias, lr0, lr1, 0);
  };
  add_mlp(&model->opacity_mlp, grads.opacity_mlp, o.mlp_opacity_lr, o.mlp_opacity_lr_final);
  add_mlp(&model->cov_mlp, grads.cov_mlp, o.mlp_cov_lr, o.mlp_cov_lr_final);
  add_mlp(&model->color_mlp, grads.color_mlp, o.mlp_color_lr, o.mlp_color_lr_final);
  if (model->config.use_feat_bank)
    add_mlp(&model->feature_bank_mlp, grads.feature_bank_mlp, o.mlp_featurebank_lr, o.mlp_featurebank_lr_final);
  if (model->config.appearance_dim > 0)
    add(&model->appearance_embedding, &grads.appearance_embedding, o.appearance_lr, o.appearance_lr_final, 0);
  return groups;
}

// 0.01 mean over the kept Gaussians of scale_x scale_y scale_z, added to the
// log-scale gradients (d prod exp(ls) / d ls_c = prod). Returns the term.
double AddScaleRegularisation(const GaussianCloud& cloud, double weight, std::vector<float>* d_log_scales) {
  const std::size_t m = cloud.size();
  if (m == 0 || weight == 0) return 0;
  double sum = 0;
  const double scale = weight / double(m);
  for (std::size_t i = 0; i < m; ++i) {
    const double volume = std::exp(double(cloud.log_scales[3 * i]) + cloud.log_scales[3 * i + 1] +
                                   cloud.log_scales[3 * i + 2]);
    sum += volume;
    for (int c = 0; c < 3; ++c) (*d_log_scales)[3 * i + c] += static_cast<float>(scale * volume);
  }
  return sum * scale;
}

double Psnr(const std::vector<float>& a, const std::vector<float>& b) {
  double sum = 0;
  for (std::size_t e = 0; e < a.size(); ++e) {
    const double d = std::clamp(double(a[e]), 0.0, 1.0) - b[e];
    sum += d * d;
  }
  const double mse = sum / double(std::max<std::size_t>(a.size(), 1));
  return mse > 0 ? -10.0 * std::log10(mse) : 100.0;
}

void CheckPhotos(const std::vector<TrainingPhoto>& photos) {
  if (photos.empty()) throw std::invalid_argument("TrainScaffold: no training photos");
  for (std::size_t v = 0; v < photos.size(); ++v) {
    const TrainingPhoto& p = photos[v];
    if (std::string error = p.camera.Validate(); !error.empty())
      throw std::invalid_argument("TrainScaffold: photo " + p.name + ": camera: " + error);
    if (!p.camera.distortion.IsZero())
      throw std::invalid_argument("TrainScaffold: photo " + p.name + ": camera has distortion (undistort first)");
    if (p.rgb.width != p.camera.width || p.rgb.height != p.camera.height || p.rgb.channels != 3)
      throw std::invalid_argument("TrainScaffold: photo " + p.name + ": image is not 3-channel " +
                                  std::to_string(p.camera.width) + "x" + std::to_string(p.camera.height));
    if (!p.mask.empty() && p.mask.size() != p.rgb.data.size() / 3)
      throw std::invalid_argument("TrainScaffold: photo " + p.name + ": mask size does not match the image");
  }
}

// The photos downscaled by factor, cameras in the pixel-centre convention;
// masks keep only pixels that were wholly used.
std::vector<TrainingPhoto> CoarsePhotos(const std::vector<TrainingPhoto>& photos, int factor) {
  std::vector<TrainingPhoto> coarse(photos.size());
  for (std::size_t v = 0; v < photos.size(); ++v) {
    const TrainingPhoto& p = photos[v];
    TrainingPhoto& c = coarse[v];
    c.name = p.name;
    c.cam_from_world = p.cam_from_world;
    const int w = std::max(1, p.camera.width / factor), h = std::max(1, p.camera.height / factor);
    c.rgb = ResizeImage(p.rgb, w, h);
    const double sx = double(w) / p.camera.width, sy = double(h) / p.camera.height;
    c.camera = p.camera;
    c.camera.width = w;
    c.camera.height = h;
    c.camera.fx *= sx;
    c.camera.fy *= sy;
    c.camera.cx = (p.camera.cx + 0.5) * sx - 0.5;
    c.camera.cy = (p.camera.cy + 0.5) * sy - 0.5;
    if (!p.mask.empty()) {
      Image mask(p.camera.width, p.camera.height, 1);
      mask.data = p.mask;
      mask = ResizeImage(mask, w, h);
      c.mask.resize(mask.data.size());
      for (std::size_t e = 0; e < c.mask.size(); ++e) c.mask[e] = mask.data[e] >= 0.999f ? 1.0f : 0.0f;
    }
  }
  return coarse;
}

class Trainer {
 public:
  Trainer(const std::vector<TrainingPhoto>& photos, const ScaffoldTrainOptions& o, ScaffoldGsModel* model,
          ScaffoldTrainSummary* summary)
      : photos_(photos), o_(o), model_(model), summary_(summary), sampler_(photos.size(), o.seed) {
    summary_->extent = CameraExtent(photos);
    grads_.Reset(*model_);
    groups_ = MakeGroups(model_, grads_, o_, summary_->extent);
    stats_.Reset(model_->anchors.size() / 3, model_->config.n_offsets);
    render_.near_plane = o.near_plane;
    render_.sh_degree = 0;
    render_.num_threads = 0;  // the caller's arena
    decode_.near_plane = o.near_plane;
    adjust_.success_threshold = o.success_threshold;
    adjust_.grad_threshold = o.densify_grad_threshold;
    adjust_.min_opacity = o.min_opacity;
    adjust_.update_depth = o.update_depth;
    adjust_.update_init_factor = o.update_init_factor;
    adjust_.update_hierarchy_factor = o.update_hierarchy_factor;
    adjust_.max_log_scale = o.max_log_scale;
    summary_->initial_anchors = model_->anchors.size() / 3;
    if (o.coarse_until > 0) coarse_ = CoarsePhotos(photos, o.coarse_factor);
  }

  void Run(const TrainCallbacks& callbacks) {
    start_ = Clock::now();
    const TrainProgressCallback& progress = callbacks.progress;
    const int progress_every = std::max(1, callbacks.progress_every);
    double next_snapshot = callbacks.snapshot_every_seconds;
    const bool timed = o_.time_budget_seconds > 0;
    planned_ = o_.iterations;
    SetInterval(planned_);
    double smoothed_loss = 0, smoothed_psnr = 0;
    int it = 0;
    for (; it < o_.iterations; ++it) {
      const double p = timed ? Elapsed() / o_.time_budget_seconds : double(it) / o_.iterations;
      if (timed && p >= 1.0) break;
      if (timed && it == kCalibrationIterations) {  // the run's length, for the adjust interval
        planned_ = std::min(o_.iterations, static_cast<int>(it / std::max(p, 1e-9)));
        SetInterval(planned_);
      }
      const auto [loss, psnr] = Iterate(it, p);
      summary_->loss_curve.push_back(static_cast<float>(loss));
      smoothed_loss = it == 0 ? loss : 0.9 * smoothed_loss + 0.1 * loss;
      smoothed_psnr = it == 0 ? psnr : 0.9 * smoothed_psnr + 0.1 * psnr;
      if (progress && ((it + 1) % progress_every == 0))
        progress(Progress(it + 1, timed, smoothed_loss, smoothed_psnr));
      if (callbacks.snapshot && Elapsed() >= next_snapshot) {
        const auto paused = Clock::now();
        callbacks.snapshot(*model_, Progress(it + 1, timed, smoothed_loss, smoothed_psnr));
        paused_seconds_ += SecondsSince(paused);
        next_snapshot += callbacks.snapshot_every_seconds;
      }
    }
    summary_->iterations = it;
    summary_->seconds = Elapsed();
    summary_->final_anchors = model_->anchors.size() / 3;
    const std::vector<float>& curve = summary_->loss_curve;
    const std::size_t tail = std::max<std::size_t>(1, curve.size() / 20);
    if (!curve.empty()) {
      double first = 0, last = 0;
      for (std::size_t i = 0; i < tail; ++i) first += curve[i], last += curve[curve.size() - 1 - i];
      summary_->first_loss = first / tail;
      summary_->last_loss = last / tail;
    }
    if (progress) progress(Progress(it, timed, smoothed_loss, smoothed_psnr));
    if (callbacks.snapshot) callbacks.snapshot(*model_, Progress(it, timed, smoothed_loss, smoothed_psnr));
  }

 private:
  static constexpr int kCalibrationIterations = 30;

  // Seconds of training, without the snapshots' time.
  double Elapsed() const { return SecondsSince(start_) - paused_seconds_; }

  void SetInterval(int iterations) {
    interval_ = o_.update_interval > 0
                    ? o_.update_interval
                    : std::max(o_.min_update_interval,
                               static_cast<int>(std::lround(100.0 * iterations / kReferenceIterations)));
    adjust_.check_interval = interval_;
  }

  TrainProgress Progress(int done, bool timed, double loss, double psnr) const {
    TrainProgress t;
    t.iteration = done;
    t.seconds = Elapsed();
    t.progress = timed ? std::min(1.0, t.seconds / o_.time_budget_seconds) : double(done) / o_.iterations;
    t.iterations = timed ? std::max(done, static_cast<int>(done / std::max(t.progress, 1e-9))) : o_.iterations;
    t.loss = loss;
    t.psnr = psnr;
    t.num_anchors = model_->anchors.size() / 3;
    t.num_kept = act_.kept_slots.size();
    t.iterations_per_second = t.seconds > 0 ? done / t.seconds : 0;
    t.eta_seconds = timed ? std::max(0.0, o_.time_budget_seconds - t.seconds)
                          : (t.iterations_per_second > 0 ? (o_.iterations - done) / t.iterations_per_second : 0);
    return t;
  }

  std::pair<double, double> Iterate(int it, double p) {
    const int v = sampler_.Next();
    const TrainingPhoto& photo = p < o_.coarse_until ? coarse_[v] : photos_[v];
    const bool appearance = model_->config.appearance_dim > 0;
    decode_.appearance_index = appearance ? v : -1;

    auto t0 = Clock::now();
    render_internal::DecodeScaffoldView(*model_, photo.camera, photo.cam_from_world, decode_, &workspace_, &act_,
                                        &cloud_, nullptr);
    auto t1 = Clock::now();
    backward_renderer_.RenderForBackward(cloud_, photo.camera, photo.cam_from_world, render_, &rendered_);
    auto t2 = Clock::now();
    PhotometricLossOptions loss_options;
    loss_options.lambda_dssim = o_.lambda_dssim;
    const PhotometricLossValue value = loss_.Evaluate(rendered_, photo.rgb.data, photo.mask, photo.camera.width,
                                                      photo.camera.height, loss_options, &d_rgb_);
    const double psnr = Psnr(rendered_, photo.rgb.data);
    auto t3 = Clock::now();
    RenderOutputGradients output;
    output.rgb = d_rgb_;
    backward_renderer_.BackwardOfLastRender(output, &backward_);
    const auto t3b = Clock::now();
    summary_->rasterizer_backward_seconds += std::chrono::duration<double>(t3b - t3).count();
    const double scale_term =
        AddScaleRegularisation(cloud_, o_.scale_regularisation, &backward_.gaussians.log_scales);
    grads_.SetZero();
    scaffold_backward_.Accumulate(*model_, act_, backward_.gaussians, {}, {decode_.appearance_index, 0}, &grads_);
    auto t4 = Clock::now();
    summary_->decode_seconds += std::chrono::duration<double>(t1 - t0).count();
    summary_->render_seconds += std::chrono::duration<double>(t2 - t1).count();
    summary_->loss_seconds += std::chrono::duration<double>(t3 - t2).count();
    summary_->backward_seconds += std::chrono::duration<double>(t4 - t3).count();

    // Statistics and adjusts, on the reference's (scaled) schedule.
    const double until = o_.update_until / kReferenceIterations;
    bool adjusted = false;
    if (p > o_.start_stat / kReferenceIterations && p < until) {
      const auto ta = Clock::now();
      training_internal::AddStatistics(act_, backward_.means2d, backward_.rendered, photo.camera.width,
                                       photo.camera.height, &stats_);
      if (p > o_.update_from / kReferenceIterations && (it + 1) % interval_ == 0) {
        Adjust(it);
        adjusted = true;
      }
      summary_->adjust_seconds += SecondsSince(ta);
    }

    const auto t5 = Clock::now();
    for (ParameterGroup& group : groups_) {
      if (adjusted && group.row > 0) continue;  // the reference's re-created parameters have no grad this step
      group.adam.Step(*group.values, *group.gradients, LearningRate(group.lr0, group.lr1, p));
    }
    summary_->adam_seconds += SecondsSince(t5);
    return {value.total + scale_term, psnr};
  }

  void Adjust(int it) {
    const CounterRandom random = CounterRandom(o_.seed).Key({0xad1u, it});
    std::size_t skipped = 0, pruned = 0;
    const std::size_t grown = training_internal::GrowAnchors(adjust_, random, model_, &stats_, &skipped);
    const std::size_t n = model_->anchors.size() / 3;
    for (ParameterGroup& group : groups_)
      if (group.row > 0) group.adam.Resize(n * group.row);
    const std::vector<uint8_t> keep = training_internal::PruneMask(adjust_, &stats_, &pruned);
    training_internal::KeepAnchors(keep, model_, &stats_);
    for (ParameterGroup& group : groups_)
      if (group.row > 0) group.adam.KeepRows(keep, group.row);
    training_internal::ClampScalings(adjust_.max_log_scale, model_);
    // The per-anchor gradients take the new shapes (their groups skip this
    // step); the MLPs' gradients are kept for their step.
    grads_.offsets.assign(model_->offsets.size(), 0.0f);
    grads_.features.assign(model_->features.size(), 0.0f);
    grads_.scalings.assign(model_->scalings.size(), 0.0f);
    summary_->grown_anchors += grown;
    summary_->pruned_anchors += pruned;
    ++summary_->adjusts;
  }

  const std::vector<TrainingPhoto>& photos_;
  std::vector<TrainingPhoto> coarse_;  // coarse_until > 0: the photos downscaled
  const ScaffoldTrainOptions& o_;
  ScaffoldGsModel* model_;
  ScaffoldTrainSummary* summary_;
  ViewSampler sampler_;
  ScaffoldGradients grads_;
  std::vector<ParameterGroup> groups_;
  AnchorStatistics stats_;
  training_internal::AdjustParameters adjust_;
  RenderOptions render_;
  ScaffoldDecodeOptions decode_;
  render_internal::ScaffoldDecodeWorkspace workspace_;
  render_internal::ScaffoldViewActivations act_;
  GaussianCloud cloud_;
  std::vector<float> rendered_;  // rgb, 3 W H
  PhotometricLoss loss_;
  std::vector<float> d_rgb_;
  BackwardRenderer backward_renderer_;
  RenderBackwardResult backward_;
  ScaffoldBackward scaffold_backward_;
  Clock::time_point start_;
  double paused_seconds_ = 0;
  int planned_ = 0, interval_ = 100;
};

}  // namespace

std::string ScaffoldTrainOptions::Validate() const {
  if (iterations < 1) return "iterations must be >= 1, got " + std::to_string(iterations);
  if (!std::isfinite(time_budget_seconds) || time_budget_seconds < 0)
    return "time_budget_seconds must be >= 0 and finite, got " + std::to_string(time_budget_seconds);
  const std::pair<const char*, double> positive[] = {
      {"offset_lr", offset_lr}, {"offset_lr_final", offset_lr_final}, {"feature_lr", feature_lr},
      {"scaling_lr", scaling_lr}, {"mlp_opacity_lr", mlp_opacity_lr}, {"mlp_opacity_lr_final", mlp_opacity_lr_final},
      {"mlp_cov_lr", mlp_cov_lr}, {"mlp_cov_lr_final", mlp_cov_lr_final}, {"mlp_color_lr", mlp_color_lr},
      {"mlp_color_lr_final", mlp_color_lr_final}, {"mlp_featurebank_lr", mlp_featurebank_lr},
      {"mlp_featurebank_lr_final", mlp_featurebank_lr_final}, {"appearance_lr", appearance_lr},
      {"appearance_lr_final", appearance_lr_final}, {"near_plane", near_plane}};
  for (const auto& [name, value] : positive)
    if (!std::isfinite(value) || value <= 0)
      return std::string(name) + " must be positive and finite, got " + std::to_string(value);
  if (!std::isfinite(lambda_dssim) || lambda_dssim < 0 || lambda_dssim > 1)
    return "lambda_dssim must be in [0, 1], got " + std::to_string(lambda_dssim);
  const std::pair<const char*, double> non_negative[] = {
      {"scale_regularisation", scale_regularisation}, {"start_stat", start_stat}, {"update_from", update_from},
      {"update_until", update_until}, {"success_threshold", success_threshold},
      {"densify_grad_threshold", densify_grad_threshold}, {"min_opacity", min_opacity}};
  for (const auto& [name, value] : non_negative)
    if (!std::isfinite(value) || value < 0)
      return std::string(name) + " must be >= 0 and finite, got " + std::to_string(value);
  if (update_interval < 0) return "update_interval must be >= 0 (0: scaled), got " + std::to_string(update_interval);
  if (min_update_interval < 1) return "min_update_interval must be >= 1, got " + std::to_string(min_update_interval);
  if (update_depth < 0 || update_init_factor < 1 || update_hierarchy_factor < 2)
    return "update_depth >= 0, update_init_factor >= 1 and update_hierarchy_factor >= 2 required, got " +
           std::to_string(update_depth) + ", " + std::to_string(update_init_factor) + ", " +
           std::to_string(update_hierarchy_factor);
  if (!std::isfinite(max_log_scale)) return "max_log_scale must be finite";
  if (!std::isfinite(coarse_until) || coarse_until < 0 || coarse_until > 1)
    return "coarse_until must be in [0, 1], got " + std::to_string(coarse_until);
  if (coarse_factor < 2) return "coarse_factor must be >= 2, got " + std::to_string(coarse_factor);
  if (num_threads < 0) return "num_threads must be >= 0, got " + std::to_string(num_threads);
  return "";
}

double CameraExtent(const std::vector<TrainingPhoto>& photos) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const TrainingPhoto& p : photos) mean += CameraCentreInWorld(p.cam_from_world);
  mean /= double(std::max<std::size_t>(photos.size(), 1));
  double radius = 0;
  for (const TrainingPhoto& p : photos) radius = std::max(radius, (CameraCentreInWorld(p.cam_from_world) - mean).norm());
  return 1.1 * radius;
}

void TrainScaffold(const std::vector<TrainingPhoto>& photos, const ScaffoldTrainOptions& options,
                   ScaffoldGsModel* model, ScaffoldTrainSummary* summary, const TrainCallbacks& callbacks) {
  if (std::string error = options.Validate(); !error.empty())
    throw std::invalid_argument("ScaffoldTrainOptions: " + error);
  CheckPhotos(photos);
  if (std::string error = model->Validate(); !error.empty())
    throw std::invalid_argument("TrainScaffold: the initial model: " + error);
  if (model->config.appearance_dim > 0 && model->num_appearance_embeddings != static_cast<int>(photos.size()))
    throw std::invalid_argument("TrainScaffold: the model has " + std::to_string(model->num_appearance_embeddings) +
                                " appearance rows for " + std::to_string(photos.size()) + " photos");
  ScaffoldTrainSummary local;
  ScaffoldTrainSummary* out = summary ? summary : &local;
  *out = {};
  const auto run = [&] {
    Trainer trainer(photos, options, model, out);
    trainer.Run(callbacks);
  };
  if (options.num_threads == 0) {
    run();
  } else {
    tbb::task_arena arena(options.num_threads);
    arena.execute(run);
  }
}

}  // namespace ugs
