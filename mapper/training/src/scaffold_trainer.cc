// The Scaffold-GS training loop (scaffold_trainer.h).
#include "ugs/training/scaffold_trainer.h"

#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include "anchor_adjust.h"
#include "training_common.h"
#include "ugs/gradients/adam.h"
#include "ugs/gradients/photometric_loss.h"
#include "ugs/gradients/rasterizer_backward.h"
#include "ugs/gradients/scaffold_backward.h"
#include "ugs/mapper/view_sampler.h"
#include "ugs/render/internal/scaffold_decode.h"
#include "ugs/render/rasterizer.h"

namespace ugs {
namespace {

using training_internal::AnchorStatistics;
using training_internal::CheckFraction;
using training_internal::CheckNonNegative;
using training_internal::CheckPositive;
using training_internal::CheckRunLength;
using training_internal::Clock;
using training_internal::kReferenceIterations;
using training_internal::LearningRate;
using training_internal::SecondsSince;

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

class Trainer {
 public:
  Trainer(const std::vector<TrainingPhoto>& photos, const ScaffoldTrainOptions& o, ScaffoldGsModel* model,
          TrainSummary* summary)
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
    summary_->initial_elements = model_->anchors.size() / 3;
    if (o.coarse_until > 0) coarse_ = training_internal::CoarsePhotos(photos, o.coarse_factor);
  }

  void Run(const TrainCallbacks& callbacks, const TrainState* resume) {
    training_internal::RunClock clock(o_.iterations, o_.time_budget_seconds);
    SetInterval(o_.iterations);
    int first = 0;
    if (resume) {
      LoadState(*resume);
      first = static_cast<int>(resume->Ints("run.iteration", 1)[0]);
      clock.Resume(resume->Double("run.elapsed"));
    }
    training_internal::TrainerSteps steps;
    steps.step = [&](int it, double p) { return Iterate(it, p); };
    steps.planned = [&](int planned) { SetInterval(std::min(o_.iterations, planned)); };
    steps.model = [&] { return SplatModel(*model_); };
    steps.counts = [&] { return std::pair{model_->anchors.size() / 3, act_.kept_slots.size()}; };
    steps.state = [&] { return SaveState(); };
    training_internal::RunIterations(clock, callbacks, steps, summary_, first);
    summary_->final_elements = model_->anchors.size() / 3;
  }

 private:
  std::vector<Adam*> Adams() {
    std::vector<Adam*> adams;
    for (ParameterGroup& g : groups_) adams.push_back(&g.adam);
    return adams;
  }

  TrainState SaveState() {
    TrainState s;
    s.model = "scaffold";
    std::vector<const Adam*> adams;
    for (ParameterGroup& g : groups_) adams.push_back(&g.adam);
    training_internal::SaveAdams(adams, &s);
    training_internal::SaveSampler(sampler_, &s);
    s.floats["stats.opacity_accum"] = stats_.opacity_accum;
    s.floats["stats.offset_gradient_accum"] = stats_.offset_gradient_accum;
    s.ints["stats.anchor_demon"] = training_internal::Widen(stats_.anchor_demon);
    s.ints["stats.offset_denom"] = training_internal::Widen(stats_.offset_denom);
    s.ints["run.interval"] = {interval_};
    return s;
  }

  void LoadState(const TrainState& s) {
    if (s.model != "scaffold")
      throw std::invalid_argument("TrainScaffold: the training state was written by the " + s.model + " trainer");
    training_internal::LoadAdams(s, Adams());
    training_internal::LoadSampler(s, photos_.size(), &sampler_);
    const long long n = static_cast<long long>(model_->anchors.size() / 3), k = model_->config.n_offsets;
    stats_.opacity_accum = s.Floats("stats.opacity_accum", n);
    stats_.offset_gradient_accum = s.Floats("stats.offset_gradient_accum", n * k);
    stats_.anchor_demon = training_internal::Narrow(s.Ints("stats.anchor_demon", n), "stats.anchor_demon");
    stats_.offset_denom = training_internal::Narrow(s.Ints("stats.offset_denom", n * k), "stats.offset_denom");
    interval_ = static_cast<int>(s.Ints("run.interval", 1)[0]);
    if (interval_ < 1) throw std::invalid_argument("training state: run.interval " + std::to_string(interval_));
    adjust_.check_interval = interval_;
  }

  void SetInterval(int iterations) {
    interval_ = o_.update_interval > 0
                    ? o_.update_interval
                    : std::max(o_.min_update_interval,
                               static_cast<int>(std::lround(100.0 * iterations / kReferenceIterations)));
    adjust_.check_interval = interval_;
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
    const double psnr = training_internal::Psnr(rendered_, photo.rgb.data);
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
    summary_->grown_elements += grown;
    summary_->pruned_elements += pruned;
    ++summary_->adjusts;
  }

  const std::vector<TrainingPhoto>& photos_;
  std::vector<TrainingPhoto> coarse_;  // coarse_until > 0: the photos downscaled
  const ScaffoldTrainOptions& o_;
  ScaffoldGsModel* model_;
  TrainSummary* summary_;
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
  int interval_ = 100;
};

}  // namespace

std::string ScaffoldTrainOptions::Validate() const {
  if (std::string error = CheckRunLength(iterations, time_budget_seconds); !error.empty()) return error;
  if (std::string error = CheckPositive({{"offset_lr", offset_lr},
                                         {"offset_lr_final", offset_lr_final},
                                         {"feature_lr", feature_lr},
                                         {"scaling_lr", scaling_lr},
                                         {"mlp_opacity_lr", mlp_opacity_lr},
                                         {"mlp_opacity_lr_final", mlp_opacity_lr_final},
                                         {"mlp_cov_lr", mlp_cov_lr},
                                         {"mlp_cov_lr_final", mlp_cov_lr_final},
                                         {"mlp_color_lr", mlp_color_lr},
                                         {"mlp_color_lr_final", mlp_color_lr_final},
                                         {"mlp_featurebank_lr", mlp_featurebank_lr},
                                         {"mlp_featurebank_lr_final", mlp_featurebank_lr_final},
                                         {"appearance_lr", appearance_lr},
                                         {"appearance_lr_final", appearance_lr_final},
                                         {"near_plane", near_plane}});
      !error.empty())
    return error;
  if (std::string error = CheckFraction("lambda_dssim", lambda_dssim); !error.empty()) return error;
  if (std::string error = CheckNonNegative({{"scale_regularisation", scale_regularisation},
                                            {"start_stat", start_stat},
                                            {"update_from", update_from},
                                            {"update_until", update_until},
                                            {"success_threshold", success_threshold},
                                            {"densify_grad_threshold", densify_grad_threshold},
                                            {"min_opacity", min_opacity}});
      !error.empty())
    return error;
  if (update_interval < 0) return "update_interval must be >= 0 (0: scaled), got " + std::to_string(update_interval);
  if (min_update_interval < 1) return "min_update_interval must be >= 1, got " + std::to_string(min_update_interval);
  if (update_depth < 0 || update_init_factor < 1 || update_hierarchy_factor < 2)
    return "update_depth >= 0, update_init_factor >= 1 and update_hierarchy_factor >= 2 required, got " +
           std::to_string(update_depth) + ", " + std::to_string(update_init_factor) + ", " +
           std::to_string(update_hierarchy_factor);
  if (!std::isfinite(max_log_scale)) return "max_log_scale must be finite";
  if (std::string error = CheckFraction("coarse_until", coarse_until); !error.empty()) return error;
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
                   ScaffoldGsModel* model, TrainSummary* summary, const TrainCallbacks& callbacks,
                   const TrainState* resume_from) {
  if (std::string error = options.Validate(); !error.empty())
    throw std::invalid_argument("ScaffoldTrainOptions: " + error);
  training_internal::CheckPhotos(photos, "TrainScaffold");
  if (std::string error = model->Validate(); !error.empty())
    throw std::invalid_argument("TrainScaffold: the initial model: " + error);
  if (model->config.appearance_dim > 0 && model->num_appearance_embeddings != static_cast<int>(photos.size()))
    throw std::invalid_argument("TrainScaffold: the model has " + std::to_string(model->num_appearance_embeddings) +
                                " appearance rows for " + std::to_string(photos.size()) + " photos");
  TrainSummary local;
  TrainSummary* out = summary ? summary : &local;
  *out = {};
  training_internal::RunInArena(options.num_threads, [&] {
    Trainer trainer(photos, options, model, out);
    trainer.Run(callbacks, resume_from);
  });
}

}  // namespace ugs
