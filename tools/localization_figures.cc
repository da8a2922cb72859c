// ugs-localization-figures: pictures of what the localizer did, for people.
// - For one query: the photo (undistorted) and the render of the map cut
//   along the image diagonal, at the prior and at each result's pose: where
//   the two halves meet without a seam, the pose is right.
// - Over all queries: the cumulative distribution of the translation and
//   rotation errors of the priors and of each result file (log axes), and
//   the calibration of each file's covariances (the share of ok poses
//   inside their ellipsoid of each level).
//
//   ugs-localization-figures --map MAP --queries Q.json --results R.json [--compare R2.json ...]
//                            [--query NAME] [--units-per-metre U] [--width W] [--config C] [--seed S]
//                            --out DIR
// - For the same query: the map's rendered uncertainty at the refined pose
//   (the paper's Eq. 7 composite, colour-mapped), with the final particle's
//   correspondences over it: inliers green, outliers red. The localizer is
//   run once more for that query (--config, seeded), keeping its
//   correspondences; the run's pose is the one drawn.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cctype>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "ugs/eval/pose_eval.h"
#include "ugs/formats/image.h"
#include "ugs/formats/map_source.h"
#include "ugs/formats/queries.h"
#include "ugs/formats/results.h"
#include "ugs/localizer.h"
#include "ugs/render/view_gaussians.h"

namespace {

namespace fs = std::filesystem;

cv::Mat ToBgr8(const std::vector<float>& rgb, int w, int h) {
  cv::Mat out(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c)
        out.at<cv::Vec3b>(y, x)[2 - c] =
            cv::saturate_cast<uint8_t>(255.0f * std::clamp(rgb[3 * (std::size_t(y) * w + x) + c], 0.f, 1.f) + 0.5f);
  return out;
}

// Photo above the diagonal from the top-right to the bottom-left corner,
// render below it, a thin white line between, and a caption.
cv::Mat DiagonalSplit(const cv::Mat& photo, const cv::Mat& render, const std::string& caption) {
  cv::Mat out = render.clone();
  const int w = out.cols, h = out.rows;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      if (double(x) / w + double(y) / h < 1.0) out.at<cv::Vec3b>(y, x) = photo.at<cv::Vec3b>(y, x);
  cv::line(out, {w - 1, 0}, {0, h - 1}, {255, 255, 255}, 1, cv::LINE_AA);
  cv::putText(out, "photo", {8, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.5, {255, 255, 255}, 1, cv::LINE_AA);
  cv::putText(out, "render", {w - 64, h - 10}, cv::FONT_HERSHEY_SIMPLEX, 0.5, {255, 255, 255}, 1, cv::LINE_AA);
  cv::rectangle(out, {0, h - 40}, {std::min(w, 8 + 7 * int(caption.size())), h - 24}, {0, 0, 0}, cv::FILLED);
  cv::putText(out, caption, {4, h - 28}, cv::FONT_HERSHEY_SIMPLEX, 0.38, {255, 255, 255}, 1, cv::LINE_AA);
  return out;
}

// A label as a file name part: letters, digits, '-' and '_' kept, the rest '_'.
std::string FileSafe(const std::string& label) {
  std::string out = label;
  for (char& c : out)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_') c = '_';
  return out;
}

// The rendered uncertainty U colour-mapped (viridis on a log scale, from its
// 5th to its 95th percentile over the pixels the map covers: U spans orders
// of magnitude; uncovered pixels grey),
// the correspondences drawn over it (inliers green discs, outliers red
// crosses), and a colour bar with its scale.
cv::Mat UncertaintyPicture(const ugs::RenderResult& render, const std::vector<float>& u,
                           const std::vector<ugs::ResultCorrespondence>& correspondences,
                           const ugs::PinholeCamera& query_camera, const ugs::PinholeCamera& picture_camera,
                           const std::string& caption) {
  const int w = render.width, h = render.height;
  std::vector<float> covered;
  for (std::size_t i = 0; i < u.size(); ++i)
    if (render.alpha[i] >= 0.5f) covered.push_back(u[i]);
  double lo = 0, hi = 1;
  if (!covered.empty()) {
    std::sort(covered.begin(), covered.end());
    lo = covered[covered.size() * 5 / 100];
    hi = covered[std::min(covered.size() - 1, covered.size() * 95 / 100)];
  }
  lo = std::max(lo, 1e-12);
  if (!(hi > lo)) hi = 2 * lo;
  const double log_lo = std::log(lo), log_range = std::log(hi) - log_lo;
  cv::Mat level(h, w, CV_8UC1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      level.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(
          255.0 * (std::log(std::max<double>(u[std::size_t(y) * w + x], lo)) - log_lo) / log_range);
  cv::Mat picture;
  cv::applyColorMap(level, picture, cv::COLORMAP_VIRIDIS);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      if (render.alpha[std::size_t(y) * w + x] < 0.5f) picture.at<cv::Vec3b>(y, x) = {90, 90, 90};
  int inliers = 0;
  for (const ugs::ResultCorrespondence& c : correspondences) {
    // From the query's pixels to the picture's, through the normalised plane.
    const double x = (c.point2D.x() - query_camera.cx) / query_camera.fx * picture_camera.fx + picture_camera.cx;
    const double y = (c.point2D.y() - query_camera.cy) / query_camera.fy * picture_camera.fy + picture_camera.cy;
    const cv::Point p(int(std::lround(x)), int(std::lround(y)));
    if (c.inlier) {
      ++inliers;
      cv::circle(picture, p, 2, {60, 220, 60}, cv::FILLED, cv::LINE_AA);
    } else {
      cv::drawMarker(picture, p, {40, 40, 230}, cv::MARKER_CROSS, 5, 1, cv::LINE_AA);
    }
  }
  // The colour bar under the picture.
  cv::Mat out(h + 44, w, CV_8UC3, cv::Scalar(255, 255, 255));
  picture.copyTo(out(cv::Rect(0, 0, w, h)));
  cv::Mat ramp(1, 256, CV_8UC1);
  for (int i = 0; i < 256; ++i) ramp.at<uint8_t>(0, i) = uint8_t(i);
  cv::Mat bar;
  cv::applyColorMap(ramp, bar, cv::COLORMAP_VIRIDIS);
  cv::resize(bar, bar, {w - 16, 8}, 0, 0, cv::INTER_NEAREST);
  bar.copyTo(out(cv::Rect(8, h + 4, w - 16, 8)));
  char text[64];
  std::snprintf(text, sizeof(text), "U %.3g (log scale)", lo);
  cv::putText(out, text, {8, h + 24}, cv::FONT_HERSHEY_SIMPLEX, 0.35, {0, 0, 0}, 1, cv::LINE_AA);
  std::snprintf(text, sizeof(text), "%.3g", hi);
  cv::putText(out, text, {w - 8 - 7 * int(std::strlen(text)), h + 24}, cv::FONT_HERSHEY_SIMPLEX, 0.35, {0, 0, 0}, 1,
              cv::LINE_AA);
  std::snprintf(text, sizeof(text), "%d inliers (green) of %zu", inliers, correspondences.size());
  cv::putText(out, caption + ", " + text, {8, h + 38}, cv::FONT_HERSHEY_SIMPLEX, 0.35, {0, 0, 0}, 1, cv::LINE_AA);
  return out;
}

struct Series {
  std::string label;
  std::vector<double> translation_cm, rotation_deg;  // sorted; infinite for a missing result
};

// Two panels side by side: fraction of queries with error below x, x on a
// log axis from the smallest finite error to the largest.
void WriteCdf(const std::vector<Series>& series, const std::string& path) {
  const int panel_w = 420, h = 320, left = 48, right = 12, top = 24, bottom = 40;
  cv::Mat image(h, 2 * panel_w, CV_8UC3, cv::Scalar(255, 255, 255));
  const cv::Scalar colours[] = {{120, 120, 120}, {40, 40, 200}, {0, 140, 255}, {160, 60, 0}, {40, 160, 40}, {160, 0, 160}};
  for (int panel = 0; panel < 2; ++panel) {
    double lo = std::numeric_limits<double>::infinity(), hi = 0;
    for (const Series& s : series)
      for (double v : panel == 0 ? s.translation_cm : s.rotation_deg)
        if (std::isfinite(v) && v > 0) lo = std::min(lo, v), hi = std::max(hi, v);
    if (!(hi > 0)) continue;
    lo = std::pow(10.0, std::floor(std::log10(lo)));
    hi = std::pow(10.0, std::ceil(std::log10(hi)));
    const int x0 = panel * panel_w + left, x1 = (panel + 1) * panel_w - right;
    const auto x_of = [&](double v) {
      return x0 + int((x1 - x0) * (std::log10(std::max(v, lo)) - std::log10(lo)) / (std::log10(hi) - std::log10(lo)));
    };
    const auto y_of = [&](double f) { return h - bottom - int((h - top - bottom) * f); };
    cv::rectangle(image, {x0, top}, {x1, h - bottom}, {0, 0, 0}, 1);
    for (double d = lo; d <= hi * 1.0001; d *= 10) {
      cv::line(image, {x_of(d), top}, {x_of(d), h - bottom}, {220, 220, 220}, 1);
      char text[32];
      std::snprintf(text, sizeof(text), "%g", d);
      cv::putText(image, text, {x_of(d) - 10, h - bottom + 16}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 0, 0});
    }
    for (double f : {0.0, 0.5, 1.0}) {
      cv::line(image, {x0, y_of(f)}, {x1, y_of(f)}, {220, 220, 220}, 1);
      char text[8];
      std::snprintf(text, sizeof(text), "%.1f", f);
      cv::putText(image, text, {x0 - 30, y_of(f) + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 0, 0});
    }
    cv::putText(image, panel == 0 ? "translation error (cm)" : "rotation error (deg)",
                {x0 + 100, h - 8}, cv::FONT_HERSHEY_SIMPLEX, 0.45, {0, 0, 0});
    cv::putText(image, "fraction of queries", {x0 + 4, top - 8}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 0, 0});
    for (std::size_t k = 0; k < series.size(); ++k) {
      const std::vector<double>& v = panel == 0 ? series[k].translation_cm : series[k].rotation_deg;
      const cv::Scalar colour = colours[k % 6];
      cv::Point previous(x0, y_of(0));
      for (std::size_t i = 0; i < v.size(); ++i) {
        if (!std::isfinite(v[i])) break;
        const cv::Point step(x_of(v[i]), previous.y), up(x_of(v[i]), y_of(double(i + 1) / v.size()));
        cv::line(image, previous, step, colour, 2, cv::LINE_AA);
        cv::line(image, step, up, colour, 2, cv::LINE_AA);
        previous = up;
      }
      if (panel == 0)
        cv::putText(image, series[k].label, {x0 + 8, top + 18 + 16 * int(k)}, cv::FONT_HERSHEY_SIMPLEX, 0.45, colour,
                    1, cv::LINE_AA);
    }
  }
  if (!cv::imwrite(path, image)) throw std::runtime_error(path + ": cannot be written");
}

// The covariance's calibration: for each level p, the share of the ok poses
// with a covariance whose error lies inside their p-ellipsoid (p on x, the
// share on y); a calibrated covariance follows the diagonal.
void WriteCalibration(const std::vector<std::pair<std::string, std::vector<double>>>& mahalanobis_sq,
                      const std::string& path) {
  const int w = 420, h = 360, left = 48, right = 12, top = 24, bottom = 40;
  cv::Mat image(h, w, CV_8UC3, cv::Scalar(255, 255, 255));
  const cv::Scalar colours[] = {{40, 40, 200}, {0, 140, 255}, {160, 60, 0}, {40, 160, 40}, {160, 0, 160}, {0, 0, 0}};
  const int x0 = left, x1 = w - right, y0 = top, y1 = h - bottom;
  const auto x_of = [&](double p) { return x0 + int((x1 - x0) * p); };
  const auto y_of = [&](double f) { return y1 - int((y1 - y0) * f); };
  cv::rectangle(image, {x0, y0}, {x1, y1}, {0, 0, 0}, 1);
  for (double f : {0.0, 0.5, 0.9, 0.95, 1.0}) {
    cv::line(image, {x0, y_of(f)}, {x1, y_of(f)}, {225, 225, 225}, 1);
    cv::line(image, {x_of(f), y0}, {x_of(f), y1}, {225, 225, 225}, 1);
    char text[8];
    std::snprintf(text, sizeof(text), "%g", f);
    if (f != 0.95) cv::putText(image, text, {x0 - 34, y_of(f) + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.38, {0, 0, 0});
    if (f == 0 || f == 0.5 || f == 1)
      cv::putText(image, text, {x_of(f) - 8, y1 + 16}, cv::FONT_HERSHEY_SIMPLEX, 0.38, {0, 0, 0});
  }
  cv::line(image, {x_of(0), y_of(0)}, {x_of(1), y_of(1)}, {150, 150, 150}, 1, cv::LINE_AA);
  cv::putText(image, "ellipsoid level", {x0 + 130, h - 8}, cv::FONT_HERSHEY_SIMPLEX, 0.45, {0, 0, 0});
  cv::putText(image, "share of ok poses inside", {x0 + 4, y0 - 8}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 0, 0});
  for (std::size_t k = 0; k < mahalanobis_sq.size(); ++k) {
    const std::vector<double>& m = mahalanobis_sq[k].second;
    if (m.empty()) continue;
    const cv::Scalar colour = colours[k % 6];
    cv::Point previous;
    for (int i = 1; i < 100; ++i) {
      const double level = i / 100.0, radius = ugs::ChiSquare6Quantile(level);
      const double inside = double(std::count_if(m.begin(), m.end(), [&](double v) { return v <= radius; })) / m.size();
      const cv::Point point(x_of(level), y_of(inside));
      if (i > 1) cv::line(image, previous, point, colour, 2, cv::LINE_AA);
      previous = point;
    }
    char label[160];
    std::snprintf(label, sizeof(label), "%s (%zu)", mahalanobis_sq[k].first.c_str(), m.size());
    cv::putText(image, label, {x0 + 8, y0 + 18 + 16 * int(k)}, cv::FONT_HERSHEY_SIMPLEX, 0.42, colour, 1,
                cv::LINE_AA);
  }
  if (!cv::imwrite(path, image)) throw std::runtime_error(path + ": cannot be written");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ugs-localization-figures: a query's photo | render split at the prior and the results' poses, and "
               "the error CDFs (docs/localization.md)"};
  std::string map_path, queries_path, results_path, query_name, out_dir;
  std::vector<std::string> compare;
  double units_per_metre = 1;
  int width = 360;
  std::string config = "default";
  uint64_t seed = 1;
  app.add_option("--map", map_path, "The map the results were localized against")->required();
  app.add_option("--queries", queries_path, "Q.json with ground truth")->required();
  app.add_option("--results", results_path, "R.json")->required();
  app.add_option("--compare", compare, "More R.json files (their poses and CDFs too)");
  app.add_option("--query", query_name, "The query of the split pictures (default: the one whose prior is farthest off)");
  app.add_option("--units-per-metre", units_per_metre, "Map units per metre (errors in cm of metres)");
  app.add_option("--width", width, "Width of the split pictures in pixels");
  app.add_option("--config", config, "Configuration of the run whose correspondences are drawn")->capture_default_str();
  app.add_option("--seed", seed, "Seed of that run")->capture_default_str();
  app.add_option("--out", out_dir, "Folder for the PNGs")->required();
  CLI11_PARSE(app, argc, argv);
  try {
    if (!(units_per_metre > 0) || !std::isfinite(units_per_metre))
      throw std::invalid_argument("--units-per-metre must be positive and finite");
    if (width < 16 || width > 8192) throw std::invalid_argument("--width must be in [16, 8192]");
    const ugs::QuerySet queries = ugs::ReadQueries(queries_path);
    std::vector<std::string> paths = {results_path};
    paths.insert(paths.end(), compare.begin(), compare.end());
    std::vector<ugs::ResultSet> results;
    for (const std::string& p : paths) results.push_back(ugs::ReadResults(p));
    fs::create_directories(out_dir);

    // CDFs: the first prior, then each file.
    std::vector<Series> series(1 + results.size());
    series[0].label = "prior";
    for (std::size_t k = 0; k < results.size(); ++k)
      series[k + 1].label = results[k].config.empty() ? fs::path(paths[k]).stem().string() : results[k].config;
    for (const ugs::Query& q : queries.queries) {
      if (!q.ground_truth) continue;
      const auto add = [&](Series& s, const ugs::Rigid3d* pose) {
        const ugs::PoseError e = pose ? ugs::ComputePoseError(*pose, *q.ground_truth) : ugs::PoseError{};
        s.translation_cm.push_back(pose ? 100 * e.translation_m / units_per_metre
                                        : std::numeric_limits<double>::infinity());
        s.rotation_deg.push_back(pose ? e.rotation_deg : std::numeric_limits<double>::infinity());
      };
      add(series[0], q.priors.empty() ? nullptr : &q.priors.front().cam_from_world);
      for (std::size_t k = 0; k < results.size(); ++k) {
        const auto it = std::find_if(results[k].results.begin(), results[k].results.end(),
                                     [&](const ugs::QueryResult& r) { return r.name == q.name; });
        add(series[k + 1], it == results[k].results.end() ? nullptr : &it->cam_from_world);
      }
    }
    for (Series& s : series) {
      std::sort(s.translation_cm.begin(), s.translation_cm.end());
      std::sort(s.rotation_deg.begin(), s.rotation_deg.end());
    }
    WriteCdf(series, (fs::path(out_dir) / "error_cdf.png").string());
    // The calibration of each file's covariances (e'C^-1e does not depend
    // on the units, both being the map's).
    std::vector<std::pair<std::string, std::vector<double>>> calibration;
    for (std::size_t k = 0; k < results.size(); ++k) {
      std::vector<double> values;
      for (const ugs::EvalRow& row : ugs::Evaluate(queries, results[k]).rows)
        if (row.found && row.status == ugs::QueryStatus::kOk && row.mahalanobis_sq >= 0) values.push_back(row.mahalanobis_sq);
      calibration.emplace_back(series[k + 1].label, std::move(values));
    }
    WriteCalibration(calibration, (fs::path(out_dir) / "calibration.png").string());

    // The split pictures of one query.
    // Default: the query whose first prior is farthest from its truth.
    auto query = queries.queries.end();
    double farthest = -1;
    for (auto it = queries.queries.begin(); it != queries.queries.end(); ++it) {
      if (!query_name.empty()) {
        if (it->name == query_name) query = it;
        continue;
      }
      if (!it->ground_truth || it->priors.empty()) continue;
      const double d = ugs::ComputePoseError(it->priors.front().cam_from_world, *it->ground_truth).translation_m;
      if (d > farthest) farthest = d, query = it;
    }
    if (query == queries.queries.end() && query_name.empty()) query = queries.queries.begin();
    if (query == queries.queries.end()) throw std::invalid_argument("--query " + query_name + " is not in " + queries_path);
    const ugs::UncertaintyMap map = ugs::ReadMapSource(map_path);
    const ugs::SplatModel& model = map.model;
    const ugs::PinholeCamera pinhole = query->camera.WithoutDistortion().Scaled(std::min(width, query->camera.width));
    const ugs::Image photo = ugs::ResizeImage(ugs::UndistortImage(ugs::ReadImage(query->image_path), query->camera),
                                              pinhole.width, pinhole.height);
    const cv::Mat photo_bgr = ToBgr8(photo.data, photo.width, photo.height);
    ugs::MapRenderer renderer;
    ugs::RenderResult render;
    const std::string stem = (fs::path(out_dir) / fs::path(query->name).stem()).string();
    const auto picture = [&](const ugs::Rigid3d& pose, const std::string& what, const std::string& file) {
      renderer.Render(model, pinhole, pose, ugs::RenderOptions{}, &render);
      char caption[160];
      if (query->ground_truth) {
        const ugs::PoseError e = ugs::ComputePoseError(pose, *query->ground_truth);
        std::snprintf(caption, sizeof(caption), "%s: %.2f cm, %.3f deg", what.c_str(),
                      100 * e.translation_m / units_per_metre, e.rotation_deg);
      } else {
        std::snprintf(caption, sizeof(caption), "%s", what.c_str());
      }
      const std::string path = stem + "_" + file + ".png";
      if (!cv::imwrite(path, DiagonalSplit(photo_bgr, ToBgr8(render.rgb, render.width, render.height), caption)))
        throw std::runtime_error(path + ": cannot be written");
      std::printf("wrote %s (%s)\n", path.c_str(), caption);
    };
    if (!query->priors.empty()) picture(query->priors.front().cam_from_world, "prior", "prior");
    for (std::size_t k = 0; k < results.size(); ++k) {
      const auto it = std::find_if(results[k].results.begin(), results[k].results.end(),
                                   [&](const ugs::QueryResult& r) { return r.name == query->name; });
      if (it != results[k].results.end())
        picture(it->cam_from_world, series[k + 1].label, FileSafe(series[k + 1].label));
    }

    // The correspondences over the uncertainty, from one more run.
    if (!query->priors.empty()) {
      ugs::LocalizeOptions options = ugs::NamedLocalizeConfig(config);
      ugs::ScaleDistancesToMapUnits(units_per_metre, &options);
      options.seed = seed;
      options.keep_correspondences = true;
      std::vector<ugs::Rigid3d> priors;
      for (const ugs::PosePrior& p : query->priors) priors.push_back(p.cam_from_world);
      const ugs::Localizer localizer(map);
      const ugs::LocalizeResult r = localizer.Refine(ugs::ReadImage(query->image_path), query->camera, priors, options);
      std::vector<float> u;
      if (map.uncertainty.empty()) {
        renderer.Render(model, pinhole, r.cam_from_world, ugs::RenderOptions{}, &render);
        u.assign(std::size_t(render.width) * render.height, 0.f);
      } else {
        renderer.RenderWithUncertainty(model, map.uncertainty, pinhole, r.cam_from_world, ugs::RenderOptions{},
                                       ugs::UncertaintyComposite::kPaperEq7, &render, &u);
      }
      const ugs::PinholeCamera full = query->camera.WithoutDistortion();
      char caption[160];
      std::snprintf(caption, sizeof(caption), "%s, %s", config.c_str(), ugs::QueryStatusName(r.status));
      const std::string path = stem + "_inliers_over_uncertainty.png";
      if (!cv::imwrite(path, UncertaintyPicture(render, u, r.correspondences, full, pinhole, caption)))
        throw std::runtime_error(path + ": cannot be written");
      std::printf("wrote %s (%s, %zu correspondences%s)\n", path.c_str(), caption, r.correspondences.size(),
                  map.uncertainty.empty() ? ", the map has no uncertainty" : "");
    }
    std::printf("wrote %s\n", (fs::path(out_dir) / "error_cdf.png").string().c_str());
    std::printf("wrote %s\n", (fs::path(out_dir) / "calibration.png").string().c_str());
  } catch (const std::exception& e) {
    std::cerr << "ugs-localization-figures: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
