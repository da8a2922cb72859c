// ugs-bench-map-file: write time, load time and size of the baked map file
// for the biker splat (152k Gaussians, from ../shared/data when present) with
// a synthetic uncertainty, for each compression, against an INRIA PLY of the
// same Gaussians written and read in the same run. Targets: load <= 0.3 s,
// file <= 1.5x the PLY.
#include <CLI/CLI.hpp>

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "bench_util.h"
#include "ugs/formats/map_file.h"
#include "ugs/formats/splat_io.h"

namespace {

using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

double Median(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  return values[values.size() / 2];
}

// Median wall time of repeats runs of fn.
template <typename Fn>
double TimeIt(int repeats, Fn&& fn) {
  std::vector<double> seconds;
  for (int r = 0; r < repeats; ++r) {
    const Clock::time_point start = Clock::now();
    fn();
    seconds.push_back(SecondsSince(start));
  }
  return Median(seconds);
}

std::string DefaultSplatPath() {
  return (std::filesystem::path(ugs::tools::SharedDataDir()) / "splats" / "playcanvas_biker.compressed.ply").string();
}

// The cloud at SH degree sh_degree: the coefficients it has are kept, the
// missing bands get small random values (a file size and load time probe).
ugs::GaussianCloud WithShDegree(const ugs::GaussianCloud& cloud, int sh_degree) {
  if (sh_degree <= cloud.sh_degree) return cloud;
  ugs::GaussianCloud padded = cloud;
  padded.sh_degree = sh_degree;
  padded.resize(cloud.size());
  padded.means = cloud.means;
  padded.log_scales = cloud.log_scales;
  padded.rotations = cloud.rotations;
  padded.opacity_logits = cloud.opacity_logits;
  const std::size_t k_old = cloud.num_sh_coefficients();
  const std::size_t k_new = padded.num_sh_coefficients();
  std::mt19937 random(3);
  std::normal_distribution<float> band(0.0f, 0.1f);
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    for (std::size_t j = 0; j < 3 * k_new; ++j) {
      padded.sh[3 * k_new * i + j] = j < 3 * k_old ? cloud.sh[3 * k_old * i + j] : band(random);
    }
  }
  return padded;
}

// Variance-like and rising away from the scene centre (as poorly observed
// periphery does), times log-normal noise; information is its inverse.
ugs::UncertaintyMap SyntheticMap(ugs::GaussianCloud cloud, const std::string& source) {
  ugs::UncertaintyMap map;
  const std::size_t n = cloud.size();
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < n; ++i) centre += Eigen::Vector3d(cloud.means[3 * i], cloud.means[3 * i + 1], cloud.means[3 * i + 2]);
  centre /= std::max<std::size_t>(n, 1);
  std::mt19937 random(7);
  std::lognormal_distribution<float> noise(0.0f, 0.5f);
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d p(cloud.means[3 * i], cloud.means[3 * i + 1], cloud.means[3 * i + 2]);
    const float u = static_cast<float>(0.01 * (1.0 + (p - centre).squaredNorm())) * noise(random);
    map.uncertainty.push_back(u);
    map.information.push_back(1.0f / u);
  }
  map.gaussians = std::move(cloud);
  map.provenance.source = source;
  map.provenance.source_format = "compressed-ply";
  map.provenance.parameter_set = "mean,log_scale";
  map.provenance.output = "rgb";
  map.provenance.uncertainty_definition = "synthetic (bench)";
  map.provenance.created_by = "ugs-bench-map-file";
  return map;
}

const char* CompressionName(ugs::MapCompression compression) {
  switch (compression) {
    case ugs::MapCompression::kNone: return "none";
    case ugs::MapCompression::kBlosc: return "blosc";
    case ugs::MapCompression::kZip: return "zip";
  }
  return "?";
}

bool SameParameters(const ugs::UncertaintyMap& a, const ugs::UncertaintyMap& b) {
  return a.gaussians.means == b.gaussians.means && a.gaussians.log_scales == b.gaussians.log_scales &&
         a.gaussians.rotations == b.gaussians.rotations &&
         a.gaussians.opacity_logits == b.gaussians.opacity_logits && a.gaussians.sh == b.gaussians.sh &&
         a.uncertainty == b.uncertainty && a.information == b.information;
}

// Median over fresh processes (this program with --load-once) of one load:
// what ugs-loc pays at start-up, with OpenVDB's symbols still to bind and
// every buffer on memory never touched before.
double ColdLoad(const char* self, const std::string& path, int repeats) {
  std::vector<double> seconds;
  for (int r = 0; r < repeats; ++r) {
    const std::string command = "'" + std::string(self) + "' --load-once '" + path + "'";
    std::FILE* child = popen(command.c_str(), "r");
    double s = 0;
    if (!child || std::fscanf(child, "%lf", &s) != 1) s = std::nan("");
    if (child) pclose(child);
    seconds.push_back(s);
  }
  return Median(seconds);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("Speed and size of the baked map file against an INRIA PLY of the same Gaussians");
  std::string splat = DefaultSplatPath();
  int repeats = 5;
  int sh_degree = 0;
  app.add_option("--splat", splat, "splat file to bake a synthetic uncertainty for");
  app.add_option("--sh-degree", sh_degree, "pad the SH to this degree with random bands")->check(CLI::Range(0, 3));
  app.add_option("--repeats", repeats, "timed loads per variant (median reported)")->check(CLI::PositiveNumber);
  std::string load_once;
  app.add_option("--load-once", load_once, "only load this map once and print the seconds (used for cold loads)");
  CLI11_PARSE(app, argc, argv);
  if (!load_once.empty()) {
    std::printf("%.4f\n", TimeIt(1, [&] { ugs::ReadMapFile(load_once); }));
    return 0;
  }

  if (!std::filesystem::exists(splat)) {
    std::printf("skipped: %s not found (set UGS_SHARED_DATA to the shared data folder)\n", splat.c_str());
    return 0;
  }
  const ugs::UncertaintyMap map = SyntheticMap(WithShDegree(ugs::ReadSplatFile(splat), sh_degree), splat);
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("ugs-bench-map-file-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);

  const std::string ply = (dir / "map.ply").string();
  ugs::WriteInriaPly(ply, map.gaussians);
  const double ply_bytes = static_cast<double>(std::filesystem::file_size(ply));
  const double ply_load = TimeIt(repeats, [&] { ugs::ReadInriaPly(ply); });
  std::printf("%zu Gaussians, SH degree %d, from %s\n", map.gaussians.size(), map.gaussians.sh_degree,
              splat.c_str());
  std::printf("INRIA PLY (baseline): %.2f MB, load %.3f s\n", ply_bytes / 1e6, ply_load);

  for (ugs::MapCompression compression :
       {ugs::MapCompression::kNone, ugs::MapCompression::kBlosc, ugs::MapCompression::kZip}) {
    const std::string path = (dir / (std::string("map-") + CompressionName(compression) + ".vdb")).string();
    const double write = TimeIt(1, [&] { ugs::WriteMapFile(path, map, {compression}); });
    const double bytes = static_cast<double>(std::filesystem::file_size(path));
    ugs::UncertaintyMap loaded;
    ugs::UncertaintyField field;
    const double load = TimeIt(repeats, [&] { loaded = ugs::ReadMapFile(path, &field); });
    const double field_load = TimeIt(repeats, [&] { field = ugs::UncertaintyField::Load(path); });
    std::printf(
        "map (%-5s): %.2f MB = %.2fx PLY, write %.3f s, load %.3f s (%.2fx PLY load; first load of a fresh "
        "process %.3f s; field alone %.3f s), field %zu voxels of %.4g, exact round trip: %s\n",
        CompressionName(compression), bytes / 1e6, bytes / ply_bytes, write, load, load / ply_load,
        ColdLoad(argv[0], path, repeats), field_load, field.active_voxels(), field.voxel_size(),
        SameParameters(map, loaded) ? "yes" : "NO");
  }

  // Point queries at the Gaussians' means, as the localizer asks for lifted points.
  const ugs::UncertaintyField field = ugs::UncertaintyField::Build(map);
  std::vector<Eigen::Vector3d> points;
  for (std::size_t i = 0; i < map.gaussians.size(); ++i) {
    points.emplace_back(map.gaussians.means[3 * i], map.gaussians.means[3 * i + 1], map.gaussians.means[3 * i + 2]);
  }
  std::vector<float> values;
  const double batch = TimeIt(repeats, [&] { values = field.At(points); });
  const double single = TimeIt(repeats, [&] {
    for (const Eigen::Vector3d& p : points) values[0] = field.At(p);
  });
  std::printf("field queries: %.0f ns each in a batch, %.0f ns one by one\n", 1e9 * batch / points.size(),
              1e9 * single / points.size());
  std::filesystem::remove_all(dir);
  return 0;
}
