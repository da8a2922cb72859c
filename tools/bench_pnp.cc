// ugs-bench-pnp: robust absolute pose on deterministic synthetic problems
// (docs/pnp-baselines.md's set-up; ugs/fixtures/synthetic_pnp.h): OpenCV's
// solvePnPRansac flags side by side with ours (LO-RANSAC, the
// uncertainty-guided UPnP, and UPnP with the EPnP minimal solver), each on the
// same problems in the same run, single-threaded. Prints per row median
// rotation / camera-centre error, failure rate, median and mean time, and
// our ratios against the best OpenCV option.
#include <CLI/CLI.hpp>
#include <opencv2/core.hpp>
#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "ugs/pnp/absolute_pose.h"
#include "ugs/fixtures/synthetic_pnp.h"

namespace {

struct Estimator {
  std::string name;
  bool ours = false;
  std::function<ugs::AbsolutePoseResult(const ugs::SyntheticPnpProblem&)> run;
};

struct Stats {
  double median_rotation = 0, median_translation_cm = 0, fail_percent = 0, median_us = 0, mean_us = 0;
  double median_cpu_us = 0;
};

// CPU time of this thread: what a call costs when the (shared, noisy)
// machine runs other work at the same time.
double ThreadCpuMicroseconds() {
  timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return 1e6 * static_cast<double>(t.tv_sec) + 1e-3 * static_cast<double>(t.tv_nsec);
}

double Median(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

std::vector<double> ParseList(const std::string& text) {
  std::vector<double> values;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) values.push_back(std::stod(item));
  return values;
}

std::string Number(double v, int digits) {
  if (std::isinf(v)) return "inf";
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.*f", digits, v);
  return buffer;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Robust absolute pose: OpenCV's solvePnPRansac against ours on synthetic problems"};
  // OpenCV at GS-CPR's 2000 iterations (the baselines of ../shared/docs/
  // pnp-baselines.md); ours at its own default cap (the stopping rule decides).
  int problems = 50, n = 500, max_iterations = 2000;
  int our_max_iterations = ugs::UpnpRansacOptions{}.max_iterations;
  std::uint64_t seed = 0;
  double threshold = 2.0;
  std::string outliers_text = "0.5,0.85", variants_text = "clean,depth-err";
  bool markdown = false, extra = false, skip_slow = false;
  std::string filter;
  bool verbose = false;
  app.add_option("--problems", problems, "Problems per row")->check(CLI::PositiveNumber);
  app.add_option("--seed", seed, "Seed of the problem set");
  app.add_option("--n", n, "Correspondences per problem")->check(CLI::PositiveNumber);
  app.add_option("--outliers", outliers_text, "Outlier ratios, comma separated");
  app.add_option("--variants", variants_text, "clean and/or depth-err, comma separated");
  app.add_option("--threshold", threshold, "Inlier threshold (px)")->check(CLI::PositiveNumber);
  app.add_option("--max-iterations", max_iterations, "OpenCV's RANSAC iterations at most")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--our-max-iterations", our_max_iterations, "Our RANSAC iterations at most (a cap; see docs/pnp.md)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_flag("--markdown", markdown, "Markdown tables");
  app.add_flag("--extra", extra, "Also our design variants (scoring, LO, refinement weighting)");
  app.add_flag("--skip-slow", skip_slow, "Leave out cv EPNP and cv USAC_MAGSAC (the slowest)");
  app.add_flag("--verbose", verbose, "Print each failure");
  double depth_error_fraction = 0.2, depth_error_min = 0.05, depth_error_max = 0.15;
  app.add_option("--depth-err-fraction", depth_error_fraction, "depth-err: fraction of the inliers moved");
  app.add_option("--depth-err-min", depth_error_min, "depth-err: smallest relative depth error");
  app.add_option("--depth-err-max", depth_error_max, "depth-err: largest relative depth error");
  app.add_option("--filter", filter, "Only the estimators whose name contains this");
  CLI11_PARSE(app, argc, argv);
  const std::vector<double> outlier_ratios = ParseList(outliers_text);
  std::vector<std::string> variants;
  {
    std::stringstream in(variants_text);
    std::string item;
    while (std::getline(in, item, ',')) {
      if (item != "clean" && item != "depth-err") {
        std::fprintf(stderr, "--variants: unknown variant '%s' (clean, depth-err)\n", item.c_str());
        return 2;
      }
      variants.push_back(item);
    }
  }
  cv::setNumThreads(1);  // every estimator single-threaded, as the localizer calls them

  std::vector<Estimator> estimators;
  auto opencv = [&](const std::string& name, int flags) {
    if (skip_slow && (flags == 1 || flags == 38)) return;
    estimators.push_back({"cv " + name, false, [=](const ugs::SyntheticPnpProblem& p) {
                            ugs::OpenCvRansacOptions o;
                            o.flags = flags;
                            o.iterations = max_iterations;
                            o.max_reprojection_error = threshold;
                            return ugs::EstimateAbsolutePoseOpenCv(p.camera, p.correspondences, o);
                          }});
  };
  opencv("EPNP (GS-CPR)", 1);
  opencv("P3P", 2);
  opencv("USAC_DEFAULT", 32);
  opencv("USAC_FAST", 35);
  opencv("USAC_ACCURATE", 36);
  opencv("USAC_MAGSAC", 38);
  auto ours = [&](const std::string& name, std::function<void(ugs::UpnpRansacOptions*)> configure) {
    estimators.push_back({"ours " + name, true, [=](const ugs::SyntheticPnpProblem& p) {
                            ugs::UpnpRansacOptions o;
                            o.max_reprojection_error = threshold;
                            o.max_iterations = our_max_iterations;
                            configure(&o);
                            return ugs::EstimateAbsolutePoseUpnp(p.camera, p.correspondences, o);
                          }});
  };
  ours("LO-RANSAC (beta 0)", [](ugs::UpnpRansacOptions* o) { o->beta = 0; });
  ours("UPnP (beta 2)", [](ugs::UpnpRansacOptions* o) { o->beta = 2; });
  ours("UPnP EPnP (beta 2)", [](ugs::UpnpRansacOptions* o) { o->solver = ugs::MinimalSolver::kEPnP; });
  if (extra) {
    ours("UPnP inlier-sum score", [](ugs::UpnpRansacOptions* o) { o->scoring = ugs::ScoringMethod::kWeightedInlierSum; });
    ours("UPnP unweighted refinement",
         [](ugs::UpnpRansacOptions* o) { o->refinement_weighting = ugs::RefinementWeighting::kUniform; });
    ours("UPnP no LO", [](ugs::UpnpRansacOptions* o) { o->local_optimization = false; });
    ours("UPnP Cauchy refinement", [](ugs::UpnpRansacOptions* o) { o->refinement_loss = ugs::RobustLoss::kCauchy; });
    ours("UPnP trivial-loss refinement", [](ugs::UpnpRansacOptions* o) { o->refinement_loss = ugs::RobustLoss::kTrivial; });
    ours("UPnP refine within thr", [](ugs::UpnpRansacOptions* o) { o->refinement_threshold_factor = 1; });
    ours("UPnP first design", [](ugs::UpnpRansacOptions* o) {  // PoseLib-like: Cauchy thr/2 on the inliers
      o->refinement_loss = ugs::RobustLoss::kCauchy;
      o->refinement_threshold_factor = 1;
      o->refinement_loss_scale = 0.5 * o->max_reprojection_error;
    });
    ours("UPnP sample 4", [](ugs::UpnpRansacOptions* o) { o->sample_size = 4; });
    ours("UPnP beta 4", [](ugs::UpnpRansacOptions* o) { o->beta = 4; });
  }

  if (!filter.empty())
    estimators.erase(std::remove_if(estimators.begin(), estimators.end(),
                                    [&](const Estimator& e) { return e.name.find(filter) == std::string::npos; }),
                     estimators.end());
  if (estimators.empty()) {
    std::fprintf(stderr, "--filter %s: no estimator left\n", filter.c_str());
    return 2;
  }
  std::printf("ugs-bench-pnp: %d problems per row, N = %d, seed %llu, threshold %.2f px, at most %d iterations "
              "(OpenCV) and %d (ours), confidence 0.99, single-threaded\n",
              problems, n, static_cast<unsigned long long>(seed), threshold, max_iterations, our_max_iterations);
  std::printf("camera 640x480, f 525; inliers 1 px noise at depths 1-4 m; failure: rotation > 5 deg, centre > 25 cm "
              "or no pose; translation = camera-centre error\n\n");
  const char* header =
      markdown ? "| N | outliers | variant | estimator | med rot (deg) | med trans (cm) | fail % | med time (us) | mean time (us) "
                 "| med CPU (us) |\n|---:|---:|---|---|---:|---:|---:|---:|---:|---:|\n"
               : "";
  std::printf("%s", header);
  if (!markdown)
    std::printf("%5s %8s %-9s %-34s %13s %14s %7s %13s %14s %12s\n", "N", "outliers", "variant", "estimator",
                "med rot (deg)", "med trans (cm)", "fail %", "med time (us)", "mean time (us)", "med CPU (us)");

  std::vector<std::string> ratio_lines;
  int row_index = 0;
  for (const double outlier_ratio : outlier_ratios) {
    for (const std::string& variant : variants) {
      std::vector<std::vector<double>> rotation(estimators.size()), translation(estimators.size()),
          time_us(estimators.size()), cpu_us(estimators.size());
      std::vector<int> failures(estimators.size(), 0);
      for (int k = 0; k < problems; ++k) {
        ugs::SyntheticPnpOptions po;
        po.num_points = n;
        po.outlier_ratio = outlier_ratio;
        po.depth_errors = variant == "depth-err";
        po.depth_error_fraction = depth_error_fraction;
        po.depth_error_min = depth_error_min;
        po.depth_error_max = depth_error_max;
        po.seed = seed * 1000003 + static_cast<std::uint64_t>(row_index) * 10007 + k;
        const ugs::SyntheticPnpProblem problem = ugs::MakeSyntheticPnpProblem(po);
        for (std::size_t e = 0; e < estimators.size(); ++e) {
          const double cpu_start = ThreadCpuMicroseconds();
          const ugs::AbsolutePoseResult r = estimators[e].run(problem);
          cpu_us[e].push_back(ThreadCpuMicroseconds() - cpu_start);
          time_us[e].push_back(1000.0 * r.time_ms);
          double rot = std::numeric_limits<double>::infinity(), trans = rot;
          if (r.success) {
            rot = ugs::RotationErrorDegrees(r.cam_from_world, problem.cam_from_world);
            trans = 100.0 * ugs::CentreError(r.cam_from_world, problem.cam_from_world);
          }
          rotation[e].push_back(rot);
          translation[e].push_back(trans);
          const bool failed = !(rot <= 5.0 && trans <= 25.0);
          failures[e] += failed;
          if (failed && verbose)
            std::printf("  failure: %s, problem %d (seed %llu): %s rot %.3f deg, centre %.2f cm, %d inliers, %d "
                        "iterations, %d LO\n",
                        estimators[e].name.c_str(), k, static_cast<unsigned long long>(po.seed),
                        r.success ? "pose" : r.failure_reason.c_str(), rot, trans, r.num_inliers, r.num_iterations,
                        r.num_local_optimizations);
        }
      }
      std::vector<Stats> stats(estimators.size());
      for (std::size_t e = 0; e < estimators.size(); ++e) {
        Stats& s = stats[e];
        s.median_rotation = Median(rotation[e]);
        s.median_translation_cm = Median(translation[e]);
        s.fail_percent = 100.0 * failures[e] / problems;
        s.median_us = Median(time_us[e]);
        s.median_cpu_us = Median(cpu_us[e]);
        double sum = 0;
        for (const double t : time_us[e]) sum += t;
        s.mean_us = sum / problems;
        const std::string outliers = Number(100.0 * outlier_ratio, 0) + " %";
        if (markdown)
          std::printf("| %d | %s | %s | %s | %s | %s | %s | %s | %s | %s |\n", n, outliers.c_str(), variant.c_str(),
                      estimators[e].name.c_str(), Number(s.median_rotation, 3).c_str(),
                      Number(s.median_translation_cm, 2).c_str(), Number(s.fail_percent, 1).c_str(),
                      Number(s.median_us, 0).c_str(), Number(s.mean_us, 0).c_str(),
                      Number(s.median_cpu_us, 0).c_str());
        else
          std::printf("%5d %8s %-9s %-34s %13s %14s %7s %13s %14s %12s\n", n, outliers.c_str(), variant.c_str(),
                      estimators[e].name.c_str(), Number(s.median_rotation, 3).c_str(),
                      Number(s.median_translation_cm, 2).c_str(), Number(s.fail_percent, 1).c_str(),
                      Number(s.median_us, 0).c_str(), Number(s.mean_us, 0).c_str(),
                      Number(s.median_cpu_us, 0).c_str());
        std::fflush(stdout);
      }
      // The best OpenCV option: fewest failures, then the lowest median
      // centre error, then rotation error. The fastest: the quickest median
      // among those with the fewest failures.
      int best = -1, fastest = -1;
      for (std::size_t e = 0; e < estimators.size(); ++e) {
        if (estimators[e].ours) continue;
        const Stats& s = stats[e];
        if (best < 0 || s.fail_percent < stats[best].fail_percent ||
            (s.fail_percent == stats[best].fail_percent &&
             (s.median_translation_cm < stats[best].median_translation_cm ||
              (s.median_translation_cm == stats[best].median_translation_cm &&
               s.median_rotation < stats[best].median_rotation))))
          best = static_cast<int>(e);
      }
      for (std::size_t e = 0; e < estimators.size() && best >= 0; ++e) {
        if (estimators[e].ours || stats[e].fail_percent != stats[best].fail_percent) continue;
        if (fastest < 0 || stats[e].median_cpu_us < stats[fastest].median_cpu_us) fastest = static_cast<int>(e);
      }
      for (std::size_t e = 0; e < estimators.size() && best >= 0 && fastest >= 0; ++e) {
        if (!estimators[e].ours) continue;
        const Stats& s = stats[e];
        // Lower error than every OpenCV option (rotation and centre)?
        bool beats_all = true;
        for (std::size_t o = 0; o < estimators.size(); ++o)
          if (!estimators[o].ours)
            beats_all &= s.median_rotation < stats[o].median_rotation &&
                         s.median_translation_cm < stats[o].median_translation_cm;
        char line[512];
        std::snprintf(line, sizeof line,
                      markdown ? "| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |"
                               : "%-6s %-9s %-34s best cv: %-22s rot x%s trans x%s speed-up x%s (vs fastest %s: x%s) "
                                 "beats every cv: %s",
                      (Number(100.0 * outlier_ratio, 0) + " %").c_str(), variant.c_str(), estimators[e].name.c_str(),
                      estimators[best].name.c_str(), Number(s.median_rotation / stats[best].median_rotation, 2).c_str(),
                      Number(s.median_translation_cm / stats[best].median_translation_cm, 2).c_str(),
                      Number(stats[best].median_cpu_us / s.median_cpu_us, 1).c_str(), estimators[fastest].name.c_str(),
                      Number(stats[fastest].median_cpu_us / s.median_cpu_us, 1).c_str(), beats_all ? "yes" : "no");
        ratio_lines.push_back(line);
      }
      ++row_index;
    }
  }
  std::printf("\nRatios against the best OpenCV option of each row (fewest failures, then lowest median centre "
              "error); speed-ups from the median CPU times; error ratios < 1 and speed-ups > 1 favour ours\n\n");
  if (markdown)
    std::printf("| outliers | variant | estimator | best cv | rot ratio | trans ratio | speed-up | fastest cv | "
                "speed-up vs fastest | lower error than every cv |\n|---:|---|---|---|---:|---:|---:|---|---:|---|\n");
  for (const std::string& line : ratio_lines) std::printf("%s\n", line.c_str());
  return 0;
}
