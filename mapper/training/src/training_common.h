// Internal to the trainers: what the Scaffold-GS and 3DGS loops share.
#pragma once

#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <functional>
#include <initializer_list>
#include <utility>
#include <string>
#include <vector>

#include "ugs/gradients/adam.h"
#include "ugs/mapper/view_sampler.h"
#include "ugs/training/training_photos.h"
#include "ugs/training/training_run.h"

namespace ugs::training_internal {

using Clock = std::chrono::steady_clock;
inline double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// Option checks both trainers' Validate share: "" or a sentence naming the
// first offending option and its value.
using NamedValue = std::pair<const char*, double>;
std::string CheckRunLength(int iterations, double time_budget_seconds);
std::string CheckPositive(std::initializer_list<NamedValue> values);     // finite, > 0
std::string CheckNonNegative(std::initializer_list<NamedValue> values);  // finite, >= 0
std::string CheckFraction(const char* name, double value);               // finite, in [0, 1]

// The length of the reference schedules (Scaffold-GS's and INRIA's).
inline constexpr double kReferenceIterations = 30000;

// lr(p) = exp((1 - p) ln lr0 + p ln lr1), the references' exponential schedule.
double LearningRate(double lr0, double lr1, double p);

// PSNR of a render (clamped to [0, 1]) against a photo, over every value.
double Psnr(const std::vector<float>& rendered, const std::vector<float>& photo);

// Throws std::invalid_argument naming the photo (by `who`) when one is not
// undistorted, not 3-channel at its camera's size, or has a mask of another size.
void CheckPhotos(const std::vector<TrainingPhoto>& photos, const std::string& who);

// The photos downscaled by factor, cameras in the pixel-centre convention;
// masks keep only pixels that were wholly used.
std::vector<TrainingPhoto> CoarsePhotos(const std::vector<TrainingPhoto>& photos, int factor);

// The run's clock: progress p from the iteration or the time budget, the
// training seconds without the snapshots' pauses, and the progress lines.
class RunClock {
 public:
  RunClock(int iterations, double time_budget_seconds);
  bool timed() const { return budget_ > 0; }
  double Elapsed() const { return SecondsSince(start_) - paused_; }
  double Progress(int it) const { return timed() ? Elapsed() / budget_ : double(it) / iterations_; }
  bool Done(int it) const { return it >= iterations_ || (timed() && Progress(it) >= 1.0); }
  void AddPause(double seconds) { paused_ += seconds; }
  // A resumed run: the seconds the earlier runs trained count as spent.
  void Resume(double elapsed_seconds) { paused_ -= elapsed_seconds; }
  TrainProgress Report(int done, double loss, double psnr, std::size_t elements, std::size_t kept) const;

 private:
  int iterations_;
  double budget_;
  Clock::time_point start_;
  double paused_ = 0;
};

// fn() in an arena of num_threads threads (0: the caller's, TBB's default).
template <typename F>
void RunInArena(int num_threads, F&& fn) {
  if (num_threads == 0) {
    fn();
  } else {
    tbb::task_arena arena(num_threads);
    arena.execute(fn);
  }
}

// Keeps the rows (row values each) whose flag is set, in order.
template <typename T>
void KeepRows(const std::vector<uint8_t>& keep, std::size_t row, std::vector<T>* values) {
  std::size_t out = 0;
  for (std::size_t i = 0; i < keep.size(); ++i) {
    if (!keep[i]) continue;
    if (out != i) std::copy_n(values->begin() + i * row, row, values->begin() + out * row);
    ++out;
  }
  values->resize(out * row);
}

// The Adam moments and step counts of parameter groups, and a view sampler,
// in and out of a TrainState (entries "adam.<g>.m", "adam.<g>.v",
// "adam.steps", "sampler.stack", "sampler.epoch").
void SaveAdams(const std::vector<const Adam*>& adams, TrainState* state);
void LoadAdams(const TrainState& state, const std::vector<Adam*>& adams);
void SaveSampler(const ViewSampler& sampler, TrainState* state);
void LoadSampler(const TrainState& state, std::size_t num_views, ViewSampler* sampler);
std::vector<int64_t> Widen(const std::vector<int32_t>& values);
std::vector<int32_t> Narrow(const std::vector<int64_t>& values, const std::string& name);

// What one trainer plugs into the shared loop.
struct TrainerSteps {
  // One iteration at progress p: returns its loss and the photo's PSNR.
  std::function<std::pair<double, double>(int iteration, double progress)> step;
  // Called once after 30 iterations with the estimated run length (time budgets).
  std::function<void(int planned_iterations)> planned;
  std::function<SplatModel()> model;                          // for snapshots
  std::function<std::pair<std::size_t, std::size_t>()> counts;  // elements, kept
  // The trainer's state after `done` iterations (its arrays; the run's
  // iteration and seconds are added by RunIterations).
  std::function<TrainState()> state;
};

// Runs steps until the clock is done, with the progress reports (smoothed
// loss and PSNR), the snapshots (their time paused out of the clock) and the
// summary's iterations, seconds and loss curve. Returns the iterations run.
// first_iteration > 0 resumes a run (clock.Resume the seconds it spent).
int RunIterations(RunClock& clock, const TrainCallbacks& callbacks, const TrainerSteps& steps, TrainSummary* summary,
                  int first_iteration = 0);

}  // namespace ugs::training_internal
