#include "training_common.h"

#include <algorithm>
#include <cmath>
#include <climits>
#include <cstdint>
#include <stdexcept>
#include <string>

namespace ugs::training_internal {

double LearningRate(double lr0, double lr1, double p) {
  if (lr0 == 0 && lr1 == 0) return 0;
  p = std::clamp(p, 0.0, 1.0);
  return std::exp((1.0 - p) * std::log(lr0) + p * std::log(lr1));
}

std::string CheckRunLength(int iterations, double time_budget_seconds) {
  if (iterations < 1) return "iterations must be >= 1, got " + std::to_string(iterations);
  if (!std::isfinite(time_budget_seconds) || time_budget_seconds < 0)
    return "time_budget_seconds must be >= 0 and finite, got " + std::to_string(time_budget_seconds);
  return "";
}

std::string CheckPositive(std::initializer_list<NamedValue> values) {
  for (const auto& [name, value] : values)
    if (!std::isfinite(value) || value <= 0)
      return std::string(name) + " must be positive and finite, got " + std::to_string(value);
  return "";
}

std::string CheckNonNegative(std::initializer_list<NamedValue> values) {
  for (const auto& [name, value] : values)
    if (!std::isfinite(value) || value < 0)
      return std::string(name) + " must be >= 0 and finite, got " + std::to_string(value);
  return "";
}

std::string CheckFraction(const char* name, double value) {
  if (!std::isfinite(value) || value < 0 || value > 1)
    return std::string(name) + " must be in [0, 1], got " + std::to_string(value);
  return "";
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

void CheckPhotos(const std::vector<TrainingPhoto>& photos, const std::string& who) {
  if (photos.empty()) throw std::invalid_argument(who + ": no training photos");
  for (const TrainingPhoto& p : photos) {
    if (std::string error = p.camera.Validate(); !error.empty())
      throw std::invalid_argument(who + ": photo " + p.name + ": camera: " + error);
    if (!p.camera.distortion.IsZero())
      throw std::invalid_argument(who + ": photo " + p.name + ": camera has distortion (undistort first)");
    if (p.rgb.width != p.camera.width || p.rgb.height != p.camera.height || p.rgb.channels != 3)
      throw std::invalid_argument(who + ": photo " + p.name + ": image is not 3-channel " +
                                  std::to_string(p.camera.width) + "x" + std::to_string(p.camera.height));
    if (!p.mask.empty() && p.mask.size() != p.rgb.data.size() / 3)
      throw std::invalid_argument(who + ": photo " + p.name + ": mask size does not match the image");
  }
}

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

RunClock::RunClock(int iterations, double budget) : iterations_(iterations), budget_(budget), start_(Clock::now()) {}

TrainProgress RunClock::Report(int done, double loss, double psnr, std::size_t elements, std::size_t kept) const {
  TrainProgress t;
  t.iteration = done;
  t.seconds = Elapsed();
  t.progress = timed() ? std::min(1.0, t.seconds / budget_) : double(done) / iterations_;
  t.iterations = timed() ? std::max(done, static_cast<int>(done / std::max(t.progress, 1e-9))) : iterations_;
  t.loss = loss;
  t.psnr = psnr;
  t.num_elements = elements;
  t.num_kept = kept;
  t.iterations_per_second = t.seconds > 0 ? done / t.seconds : 0;
  t.eta_seconds = timed() ? std::max(0.0, budget_ - t.seconds)
                          : (t.iterations_per_second > 0 ? (iterations_ - done) / t.iterations_per_second : 0);
  return t;
}

void SaveAdams(const std::vector<const Adam*>& adams, TrainState* state) {
  std::vector<int64_t> steps;
  for (std::size_t g = 0; g < adams.size(); ++g) {
    state->floats["adam." + std::to_string(g) + ".m"] = adams[g]->first_moment();
    state->floats["adam." + std::to_string(g) + ".v"] = adams[g]->second_moment();
    steps.push_back(adams[g]->step_count());
  }
  state->ints["adam.steps"] = steps;
}

void LoadAdams(const TrainState& state, const std::vector<Adam*>& adams) {
  const std::vector<int64_t>& steps = state.Ints("adam.steps", static_cast<long long>(adams.size()));
  for (std::size_t g = 0; g < adams.size(); ++g) {
    const long long n = static_cast<long long>(adams[g]->size());
    adams[g]->Restore(steps[g], state.Floats("adam." + std::to_string(g) + ".m", n),
                      state.Floats("adam." + std::to_string(g) + ".v", n));
  }
}

void SaveSampler(const ViewSampler& sampler, TrainState* state) {
  state->ints["sampler.stack"] = std::vector<int64_t>(sampler.stack().begin(), sampler.stack().end());
  state->ints["sampler.epoch"] = {sampler.epoch()};
}

void LoadSampler(const TrainState& state, std::size_t num_views, ViewSampler* sampler) {
  std::vector<int> stack;
  for (int64_t v : state.Ints("sampler.stack")) {
    if (v < 0 || v >= static_cast<int64_t>(num_views))
      throw std::invalid_argument("training state: sampler.stack names photo " + std::to_string(v) + " of " +
                                  std::to_string(num_views));
    stack.push_back(static_cast<int>(v));
  }
  sampler->Restore(std::move(stack), state.Ints("sampler.epoch", 1)[0]);
}

std::vector<int64_t> Widen(const std::vector<int32_t>& values) { return {values.begin(), values.end()}; }

std::vector<int32_t> Narrow(const std::vector<int64_t>& values, const std::string& name) {
  std::vector<int32_t> out;
  out.reserve(values.size());
  for (int64_t v : values) {
    if (v < 0 || v > INT32_MAX) throw std::invalid_argument("training state: " + name + " holds " + std::to_string(v));
    out.push_back(static_cast<int32_t>(v));
  }
  return out;
}

int RunIterations(RunClock& clock, const TrainCallbacks& callbacks, const TrainerSteps& steps, TrainSummary* summary,
                  int first_iteration) {
  constexpr int kCalibrationIterations = 30;
  const int progress_every = std::max(1, callbacks.progress_every);
  double next_snapshot = callbacks.snapshot_every_seconds;
  double loss_avg = 0, psnr_avg = 0;
  const auto report = [&](int done) {
    const auto [elements, kept] = steps.counts();
    return clock.Report(done, loss_avg, psnr_avg, elements, kept);
  };
  int it = first_iteration;
  for (; !clock.Done(it); ++it) {
    const double p = clock.Progress(it);
    if (clock.timed() && it == kCalibrationIterations && steps.planned)
      steps.planned(static_cast<int>(it / std::max(p, 1e-9)));
    const auto [loss, psnr] = steps.step(it, p);
    summary->loss_curve.push_back(static_cast<float>(loss));
    loss_avg = it == first_iteration ? loss : 0.9 * loss_avg + 0.1 * loss;
    psnr_avg = it == first_iteration ? psnr : 0.9 * psnr_avg + 0.1 * psnr;
    if (callbacks.progress && (it + 1) % progress_every == 0) callbacks.progress(report(it + 1));
    if (callbacks.snapshot && clock.Elapsed() >= next_snapshot) {
      const auto paused = Clock::now();
      callbacks.snapshot(steps.model(), report(it + 1));
      clock.AddPause(SecondsSince(paused));
      next_snapshot += callbacks.snapshot_every_seconds;
    }
    if (callbacks.checkpoint && callbacks.checkpoint_every > 0 && (it + 1) % callbacks.checkpoint_every == 0 &&
        !clock.Done(it + 1)) {
      const auto paused = Clock::now();
      TrainState state = steps.state();
      state.ints["run.iteration"] = {it + 1};
      state.doubles["run.elapsed"] = {clock.Elapsed()};
      callbacks.checkpoint(steps.model(), state);
      clock.AddPause(SecondsSince(paused));
    }
  }
  summary->iterations = it;
  summary->seconds = clock.Elapsed();
  const std::vector<float>& curve = summary->loss_curve;
  if (!curve.empty()) {
    const std::size_t tail = std::max<std::size_t>(1, curve.size() / 20);
    double first = 0, last = 0;
    for (std::size_t i = 0; i < tail; ++i) first += curve[i], last += curve[curve.size() - 1 - i];
    summary->first_loss = first / tail;
    summary->last_loss = last / tail;
  }
  if (callbacks.progress) callbacks.progress(report(it));
  if (callbacks.snapshot) callbacks.snapshot(steps.model(), report(it));
  return it;
}

}  // namespace ugs::training_internal
