// The 3DGS training loop (gaussian_trainer.h).
#include "ugs/training/gaussian_trainer.h"

#include <tbb/task_arena.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "point_knn.h"
#include "training_common.h"
#include "ugs/gradients/adam.h"
#include "ugs/gradients/photometric_loss.h"
#include "ugs/gradients/rasterizer_backward.h"
#include "ugs/mapper/counter_random.h"
#include "ugs/mapper/view_sampler.h"
#include "ugs/training/scaffold_trainer.h"

namespace ugs {
namespace {

using namespace training_internal;

float Logit(float p) { return std::log(p / (1.0f - p)); }

// Rows of `row` floats of values: appends copies of the flagged rows.
void AppendRows(const std::vector<uint8_t>& flags, std::size_t row, std::vector<float>* values) {
  const std::size_t n = flags.size();
  for (std::size_t i = 0; i < n; ++i)
    if (flags[i]) values->insert(values->end(), values->begin() + i * row, values->begin() + (i + 1) * row);
}

class GaussianTrainer {
 public:
  GaussianTrainer(const std::vector<TrainingPhoto>& photos, const GaussianTrainOptions& o, GaussianCloud* cloud,
                  TrainSummary* summary)
      : photos_(photos), o_(o), cloud_(cloud), summary_(summary), sampler_(photos.size(), o.seed) {
    extent_ = summary_->extent = CameraExtent(photos);
    const AdamOptions adam{0.9, 0.999, 1e-15};
    const std::size_t n = cloud_->size(), k = cloud_->num_sh_coefficients();
    groups_.push_back({&cloud_->means, &gradients_.means, 3, Adam(3 * n, adam)});
    groups_.push_back({&cloud_->log_scales, &gradients_.log_scales, 3, Adam(3 * n, adam)});
    groups_.push_back({&cloud_->rotations, &gradients_.rotations, 4, Adam(4 * n, adam)});
    groups_.push_back({&cloud_->opacity_logits, &gradients_.opacity_logits, 1, Adam(n, adam)});
    groups_.push_back({&cloud_->sh, &gradients_.sh, 3 * k, Adam(3 * k * n, adam)});
    sh_rates_.resize(3 * k);
    summary_->initial_elements = n;
    render_.near_plane = o.near_plane;
    render_.num_threads = 0;
    if (o.coarse_until > 0) coarse_ = CoarsePhotos(photos, o.coarse_factor);
    ResetStatistics();
  }

  void Run(const TrainCallbacks& callbacks, const TrainState* resume) {
    RunClock clock(o_.iterations, o_.time_budget_seconds);
    SetIntervals(o_.iterations);
    int first = 0;
    if (resume) {
      LoadState(*resume);
      first = static_cast<int>(resume->Ints("run.iteration", 1)[0]);
      clock.Resume(resume->Double("run.elapsed"));
    }
    TrainerSteps steps;
    steps.step = [&](int it, double p) { return Iterate(it, p); };
    steps.planned = [&](int planned) { SetIntervals(std::min(o_.iterations, planned)); };
    steps.model = [&] { return SplatModel(*cloud_); };
    steps.counts = [&] { return std::pair{cloud_->size(), rendered_count_}; };
    steps.state = [&] { return SaveState(); };
    RunIterations(clock, callbacks, steps, summary_, first);
    summary_->final_elements = cloud_->size();
  }

 private:
  struct Group {
    std::vector<float>* values;
    const std::vector<float>* gradients;
    std::size_t row;
    Adam adam;
  };

  TrainState SaveState() const {
    TrainState s;
    s.model = "3dgs";
    std::vector<const Adam*> adams;
    for (const Group& g : groups_) adams.push_back(&g.adam);
    SaveAdams(adams, &s);
    SaveSampler(sampler_, &s);
    s.floats["stats.gradient_accum"] = gradient_accum_;
    s.ints["stats.gradient_denom"] = Widen(gradient_denom_);
    s.ints["run.intervals"] = {densify_interval_, reset_interval_};
    return s;
  }

  void LoadState(const TrainState& s) {
    if (s.model != "3dgs")
      throw std::invalid_argument("TrainGaussians: the training state was written by the " + s.model + " trainer");
    std::vector<Adam*> adams;
    for (Group& g : groups_) adams.push_back(&g.adam);
    LoadAdams(s, adams);
    LoadSampler(s, photos_.size(), &sampler_);
    const long long n = static_cast<long long>(cloud_->size());
    gradient_accum_ = s.Floats("stats.gradient_accum", n);
    gradient_denom_ = Narrow(s.Ints("stats.gradient_denom", n), "stats.gradient_denom");
    const std::vector<int64_t>& intervals = s.Ints("run.intervals", 2);
    if (intervals[0] < 1 || intervals[1] < 1) throw std::invalid_argument("training state: run.intervals < 1");
    densify_interval_ = static_cast<int>(intervals[0]);
    reset_interval_ = static_cast<int>(intervals[1]);
  }

  // Reference iterations -> this run's iterations.
  int Scaled(double reference_iterations, int planned, int minimum) const {
    return std::max(minimum, static_cast<int>(std::lround(reference_iterations * planned / kReferenceIterations)));
  }
  void SetIntervals(int planned) {
    densify_interval_ = Scaled(o_.densification_interval, planned, o_.min_densification_interval);
    reset_interval_ = Scaled(o_.opacity_reset_interval, planned, 10 * o_.min_densification_interval);
  }

  void ResetStatistics() {
    gradient_accum_.assign(cloud_->size(), 0.0f);
    gradient_denom_.assign(cloud_->size(), 0);
  }

  std::pair<double, double> Iterate(int it, double p) {
    const int v = sampler_.Next();
    const TrainingPhoto& photo = p < o_.coarse_until ? coarse_[v] : photos_[v];
    render_.sh_degree =
        std::min(o_.sh_degree, static_cast<int>(p * kReferenceIterations / o_.sh_increase_interval));
    auto t0 = Clock::now();
    backward_renderer_.RenderForBackward(*cloud_, photo.camera, photo.cam_from_world, render_, &rendered_);
    auto t1 = Clock::now();
    PhotometricLossOptions loss_options;
    loss_options.lambda_dssim = o_.lambda_dssim;
    const PhotometricLossValue value = loss_.Evaluate(rendered_, photo.rgb.data, photo.mask, photo.camera.width,
                                                      photo.camera.height, loss_options, &d_rgb_);
    const double psnr = Psnr(rendered_, photo.rgb.data);
    auto t2 = Clock::now();
    RenderOutputGradients output;
    output.rgb = d_rgb_;
    backward_renderer_.BackwardOfLastRender(output, &backward_);
    gradients_ = std::move(backward_.gaussians);
    auto t3 = Clock::now();
    summary_->render_seconds += std::chrono::duration<double>(t1 - t0).count();
    summary_->loss_seconds += std::chrono::duration<double>(t2 - t1).count();
    summary_->backward_seconds += std::chrono::duration<double>(t3 - t2).count();
    summary_->rasterizer_backward_seconds += std::chrono::duration<double>(t3 - t2).count();
    rendered_count_ = 0;
    for (uint8_t r : backward_.rendered) rendered_count_ += r;

    const double until = o_.densify_until / kReferenceIterations;
    bool densified = false;
    if (p < until) {
      const auto ta = Clock::now();
      const float sx = 0.5f * photo.camera.width, sy = 0.5f * photo.camera.height;
      for (std::size_t i = 0; i < cloud_->size(); ++i) {
        if (!backward_.rendered[i]) continue;
        const float gx = backward_.means2d[2 * i] * sx, gy = backward_.means2d[2 * i + 1] * sy;
        gradient_accum_[i] += std::sqrt(gx * gx + gy * gy);
        gradient_denom_[i] += 1;
      }
      if (p > o_.densify_from / kReferenceIterations && (it + 1) % densify_interval_ == 0) {
        Densify(it);
        densified = true;
      }
      if ((it + 1) % reset_interval_ == 0) ResetOpacity();
      summary_->adjust_seconds += SecondsSince(ta);
    }
    const auto t4 = Clock::now();
    // The reference's densification re-creates every parameter: no step then.
    if (!densified) Step(p);
    summary_->adam_seconds += SecondsSince(t4);
    return {value.total, psnr};
  }

  void Step(double p) {
    const double mean_lr = LearningRate(o_.position_lr * extent_, o_.position_lr_final * extent_, p);
    const double rates[4] = {mean_lr, o_.scaling_lr, o_.rotation_lr, o_.opacity_lr};
    for (int g = 0; g < 4; ++g) groups_[g].adam.Step(*groups_[g].values, *groups_[g].gradients, rates[g]);
    for (std::size_t c = 0; c < sh_rates_.size(); ++c) sh_rates_[c] = c < 3 ? o_.feature_lr : o_.feature_lr / 20.0;
    groups_[4].adam.StepPerColumn(*groups_[4].values, *groups_[4].gradients, sh_rates_);
  }

  // Appends copies of the flagged Gaussians (zero Adam moments).
  void Append(const std::vector<uint8_t>& flags) {
    for (Group& g : groups_) {
      AppendRows(flags, g.row, g.values);
      g.adam.Resize(g.values->size());
    }
  }
  void Keep(const std::vector<uint8_t>& keep) {
    for (Group& g : groups_) {
      KeepRows(keep, g.row, g.values);
      g.adam.KeepRows(keep, g.row);
    }
  }

  float MaxScale(std::size_t i) const {
    const float* s = &cloud_->log_scales[3 * i];
    return std::exp(std::max({s[0], s[1], s[2]}));
  }

  void Densify(int it) {
    const std::size_t n0 = cloud_->size();
    const float threshold = static_cast<float>(o_.densify_grad_threshold);
    const float dense = static_cast<float>(o_.percent_dense * extent_);
    std::vector<float> gradient(n0);
    for (std::size_t i = 0; i < n0; ++i)
      gradient[i] = gradient_denom_[i] > 0 ? gradient_accum_[i] / gradient_denom_[i] : 0.0f;
    // Clone the small ones.
    std::vector<uint32_t> candidates;
    for (std::size_t i = 0; i < n0; ++i)
      if (gradient[i] >= threshold) candidates.push_back(static_cast<uint32_t>(i));
    // Each clone or split adds one Gaussian: keep the largest gradients under the cap.
    const std::size_t room = o_.max_gaussians == 0 ? candidates.size()
                                                   : (o_.max_gaussians > n0 ? o_.max_gaussians - n0 : 0);
    if (candidates.size() > room) {
      std::stable_sort(candidates.begin(), candidates.end(),
                       [&](uint32_t a, uint32_t b) { return gradient[a] > gradient[b]; });
      candidates.resize(room);
      summary_->capped_densifications += 1;
    }
    std::vector<uint8_t> clone(n0, 0), split(n0, 0);
    std::size_t clones = 0, splits = 0;
    for (uint32_t i : candidates) {
      if (MaxScale(i) <= dense) clone[i] = 1, ++clones;
      else split[i] = 1, ++splits;
    }
    Append(clone);
    // Split the large ones in two, sampled from their own Gaussian, scales / 1.6.
    const std::size_t n1 = cloud_->size();
    std::vector<uint8_t> twice(n1, 0);
    for (std::size_t i = 0; i < n0; ++i) twice[i] = split[i];
    const std::size_t first_new = n1;
    Append(twice);
    Append(twice);
    const CounterRandom random = CounterRandom(o_.seed).Key({0x5b1u, it});
    std::size_t slot = first_new;
    for (int copy = 0; copy < 2; ++copy) {
      for (std::size_t i = 0; i < n0; ++i) {
        if (!split[i]) continue;
        const float* q = &cloud_->rotations[4 * i];
        const Eigen::Matrix3f rotation = Eigen::Quaternionf(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix();
        const CounterRandom draws = random.Key({static_cast<int64_t>(i), copy});
        Eigen::Vector3f sample;
        for (int c = 0; c < 3; ++c)
          sample[c] = static_cast<float>(draws.Normal(c)) * std::exp(cloud_->log_scales[3 * i + c]);
        const Eigen::Vector3f offset = rotation * sample;
        for (int c = 0; c < 3; ++c) {
          cloud_->means[3 * slot + c] = cloud_->means[3 * i + c] + offset[c];
          cloud_->log_scales[3 * slot + c] = cloud_->log_scales[3 * i + c] - std::log(0.8f * 2.0f);
        }
        ++slot;
      }
    }
    // Prune: the split originals, the transparent, and after the first
    // opacity reset the ones larger than max_world_size x extent.
    const bool big_pruning = it + 1 > reset_interval_;
    const float world = static_cast<float>(o_.max_world_size * extent_);
    std::vector<uint8_t> keep(cloud_->size(), 1);
    std::size_t pruned = 0;
    for (std::size_t i = 0; i < keep.size(); ++i) {
      const float opacity = 1.0f / (1.0f + std::exp(-cloud_->opacity_logits[i]));
      const bool drop = (i < n0 && split[i]) || opacity < o_.min_opacity || (big_pruning && MaxScale(i) > world);
      if (drop) keep[i] = 0, pruned += !(i < n0 && split[i]);
    }
    Keep(keep);
    ResetStatistics();
    summary_->grown_elements += clones + splits;
    summary_->pruned_elements += pruned;
    ++summary_->adjusts;
  }

  // Opacities to at most 0.01, their Adam moments zeroed (the reference's replace_tensor_to_optimizer).
  void ResetOpacity() {
    const float limit = Logit(0.01f);
    for (float& logit : cloud_->opacity_logits) logit = std::min(logit, limit);
    Adam& adam = groups_[3].adam;
    adam.Resize(0);
    adam.Resize(cloud_->size());
  }

  const std::vector<TrainingPhoto>& photos_;
  std::vector<TrainingPhoto> coarse_;
  const GaussianTrainOptions& o_;
  GaussianCloud* cloud_;
  TrainSummary* summary_;
  ViewSampler sampler_;
  double extent_ = 1;
  GaussianGradients gradients_;
  std::vector<Group> groups_;
  std::vector<double> sh_rates_;
  std::vector<float> gradient_accum_;
  std::vector<int32_t> gradient_denom_;
  int densify_interval_ = 100, reset_interval_ = 3000;
  RenderOptions render_;
  BackwardRenderer backward_renderer_;
  RenderBackwardResult backward_;
  PhotometricLoss loss_;
  std::vector<float> rendered_, d_rgb_;
  std::size_t rendered_count_ = 0;
};

}  // namespace

std::string GaussianTrainOptions::Validate() const {
  if (std::string error = CheckRunLength(iterations, time_budget_seconds); !error.empty()) return error;
  if (std::string error = CheckPositive({{"position_lr", position_lr},
                                         {"position_lr_final", position_lr_final},
                                         {"feature_lr", feature_lr},
                                         {"opacity_lr", opacity_lr},
                                         {"scaling_lr", scaling_lr},
                                         {"rotation_lr", rotation_lr},
                                         {"sh_increase_interval", sh_increase_interval},
                                         {"densification_interval", densification_interval},
                                         {"opacity_reset_interval", opacity_reset_interval},
                                         {"percent_dense", percent_dense},
                                         {"max_world_size", max_world_size},
                                         {"near_plane", near_plane}});
      !error.empty())
    return error;
  if (std::string error = CheckNonNegative({{"densify_from", densify_from},
                                            {"densify_until", densify_until},
                                            {"densify_grad_threshold", densify_grad_threshold},
                                            {"min_opacity", min_opacity}});
      !error.empty())
    return error;
  if (std::string error = CheckFraction("lambda_dssim", lambda_dssim); !error.empty()) return error;
  if (sh_degree < 0 || sh_degree > 3) return "sh_degree must be in 0..3, got " + std::to_string(sh_degree);
  if (min_densification_interval < 1)
    return "min_densification_interval must be >= 1, got " + std::to_string(min_densification_interval);
  if (std::string error = CheckFraction("coarse_until", coarse_until); !error.empty()) return error;
  if (coarse_factor < 2) return "coarse_factor must be >= 2, got " + std::to_string(coarse_factor);
  if (num_threads < 0) return "num_threads must be >= 0, got " + std::to_string(num_threads);
  return "";
}

GaussianCloud InitialGaussians(const std::vector<Eigen::Vector3d>& points, const std::vector<Eigen::Vector3f>& rgb,
                               int sh_degree) {
  if (points.empty()) throw std::invalid_argument("InitialGaussians: no initial points");
  if (!rgb.empty() && rgb.size() != points.size())
    throw std::invalid_argument("InitialGaussians: " + std::to_string(rgb.size()) + " colours for " +
                                std::to_string(points.size()) + " points");
  for (std::size_t i = 0; i < points.size(); ++i)
    if (!points[i].allFinite())
      throw std::invalid_argument("InitialGaussians: initial point " + std::to_string(i) + " is not finite");
  GaussianCloud cloud;
  cloud.sh_degree = sh_degree;
  cloud.resize(points.size());
  const std::vector<double> d2 = MeanSquaredKnnDistance(points);
  const int k = cloud.num_sh_coefficients();
  for (std::size_t i = 0; i < points.size(); ++i) {
    const float s = static_cast<float>(std::log(std::sqrt(std::max(d2[i], 1e-7))));
    for (int c = 0; c < 3; ++c) {
      cloud.means[3 * i + c] = static_cast<float>(points[i][c]);
      cloud.log_scales[3 * i + c] = s;
      const float colour = rgb.empty() ? 0.5f : rgb[i][c];
      cloud.sh[i * k * 3 + c] = (colour - 0.5f) / static_cast<float>(kShC0);
    }
    cloud.rotations[4 * i] = 1.0f;
    cloud.opacity_logits[i] = Logit(0.1f);
  }
  return cloud;
}

void TrainGaussians(const std::vector<TrainingPhoto>& photos, const GaussianTrainOptions& options,
                    GaussianCloud* cloud, TrainSummary* summary, const TrainCallbacks& callbacks,
                    const TrainState* resume_from) {
  if (std::string error = options.Validate(); !error.empty())
    throw std::invalid_argument("GaussianTrainOptions: " + error);
  CheckPhotos(photos, "TrainGaussians");
  if (std::string error = cloud->Validate(); !error.empty())
    throw std::invalid_argument("TrainGaussians: the initial cloud: " + error);
  if (cloud->size() == 0) throw std::invalid_argument("TrainGaussians: the initial cloud is empty");
  TrainSummary local;
  TrainSummary* out = summary ? summary : &local;
  *out = {};
  RunInArena(options.num_threads, [&] {
    GaussianTrainer trainer(photos, options, cloud, out);
    trainer.Run(callbacks, resume_from);
  });
}

}  // namespace ugs
