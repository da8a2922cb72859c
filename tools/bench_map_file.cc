// ugs-bench-map-file: write time, load time and size of the baked map file
// for the biker splat (152k Gaussians, from ../shared/data when present) with
// a synthetic uncertainty, for each compression, against an INRIA PLY of the
// same Gaussians written and read in the same run. Targets: load <= 0.3 s,
// file <= 1.5x the PLY. With --scaffold: a Scaffold-GS map with the biker's
// means as anchors, its checkpoint folder (the reference's PLY layout, the
// default fixture's real TorchScript MLPs) against the map file.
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
#include "ugs/formats/scaffold_checkpoint.h"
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
  map.model = std::move(cloud);
  map.provenance.source = source;
  map.provenance.source_format = "compressed-ply";
  map.provenance.parameter_set = "mean,log_scale";
  map.provenance.output = "rgb";
  map.provenance.uncertainty_definition = "synthetic (bench)";
  map.provenance.created_by = "ugs-bench-map-file";
  return map;
}

const ugs::GaussianCloud& Cloud(const ugs::UncertaintyMap& map) { return std::get<ugs::GaussianCloud>(map.model); }

const char* CompressionName(ugs::MapCompression compression) {
  switch (compression) {
    case ugs::MapCompression::kNone: return "none";
    case ugs::MapCompression::kBlosc: return "blosc";
    case ugs::MapCompression::kZip: return "zip";
  }
  return "?";
}

bool SameParameters(const ugs::UncertaintyMap& a, const ugs::UncertaintyMap& b) {
  return Cloud(a).means == Cloud(b).means && Cloud(a).log_scales == Cloud(b).log_scales &&
         Cloud(a).rotations == Cloud(b).rotations &&
         Cloud(a).opacity_logits == Cloud(b).opacity_logits && Cloud(a).sh == Cloud(b).sh &&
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

// The 79-float vertex of Scaffold-GS's save_ply (scaffold-gs.md 2.4).
void WriteScaffoldPly(const std::string& path, const ugs::ScaffoldGsModel& m) {
  const int k = m.config.n_offsets, f = m.config.feat_dim;
  std::string header = "ply\nformat binary_little_endian 1.0\nelement vertex " + std::to_string(m.num_anchors()) + "\n";
  std::vector<std::string> names = {"x", "y", "z", "nx", "ny", "nz"};
  for (int i = 0; i < 3 * k; ++i) names.push_back("f_offset_" + std::to_string(i));
  for (int i = 0; i < f; ++i) names.push_back("f_anchor_feat_" + std::to_string(i));
  names.push_back("opacity");
  for (int i = 0; i < 6; ++i) names.push_back("scale_" + std::to_string(i));
  for (int i = 0; i < 4; ++i) names.push_back("rot_" + std::to_string(i));
  for (const std::string& name : names) header += "property float " + name + "\n";
  header += "end_header\n";
  std::vector<float> rows;
  rows.reserve(m.num_anchors() * names.size());
  for (std::size_t a = 0; a < m.num_anchors(); ++a) {
    for (int c = 0; c < 3; ++c) rows.push_back(m.anchors[3 * a + c]);
    for (int c = 0; c < 3; ++c) rows.push_back(0.0f);
    for (int c = 0; c < 3; ++c)  // channel-major: f_offset_{c k + j} = offset[j][c]
      for (int j = 0; j < k; ++j) rows.push_back(m.offsets[3 * (a * k + j) + c]);
    for (int i = 0; i < f; ++i) rows.push_back(m.features[a * f + i]);
    rows.push_back(m.opacity_logits[a]);
    for (int i = 0; i < 6; ++i) rows.push_back(m.scalings[6 * a + i]);
    for (int i = 0; i < 4; ++i) rows.push_back(m.rotations[4 * a + i]);
  }
  std::FILE* file = std::fopen(path.c_str(), "wb");
  if (!file) throw std::runtime_error("cannot write " + path);
  std::fwrite(header.data(), 1, header.size(), file);
  std::fwrite(rows.data(), sizeof(float), rows.size(), file);
  std::fclose(file);
}

std::size_t FolderBytes(const std::filesystem::path& folder) {
  std::size_t bytes = 0;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(folder))
    if (entry.is_regular_file()) bytes += entry.file_size();
  return bytes;
}

// A checkpoint folder of the biker's means as anchors: the default fixture's
// cfg_args and MLPs, random offsets, features and scalings of plausible size.
std::filesystem::path MakeScaffoldFolder(const ugs::GaussianCloud& cloud, const std::filesystem::path& dir) {
  const std::filesystem::path fixture =
      std::filesystem::path(UGS_SOURCE_DIR) / "tests/fixtures/scaffold_gs/default";
  ugs::ScaffoldGsModel model = ugs::ReadScaffoldCheckpoint(fixture.string());
  const std::size_t n = cloud.size(), k = model.config.n_offsets, f = model.config.feat_dim;
  std::mt19937 random(5);
  std::normal_distribution<float> unit(0.0f, 1.0f);
  model.anchors = cloud.means;
  model.offsets.resize(3 * n * k);
  for (float& v : model.offsets) v = 0.5f * unit(random);
  model.features.resize(n * f);
  for (float& v : model.features) v = 0.3f * unit(random);
  model.scalings.resize(6 * n);
  for (float& v : model.scalings) v = -4.0f + 0.3f * unit(random);
  model.rotations.assign(4 * n, 0.0f);
  for (std::size_t a = 0; a < n; ++a) model.rotations[4 * a] = 1.0f;
  model.opacity_logits.assign(n, -2.197f);
  const std::filesystem::path folder = dir / "scaffold";
  const std::filesystem::path iteration = folder / "point_cloud" / "iteration_30000";
  std::filesystem::create_directories(iteration);
  std::filesystem::copy_file(fixture / "cfg_args", folder / "cfg_args");
  for (const char* mlp : {"opacity_mlp.pt", "cov_mlp.pt", "color_mlp.pt"})
    std::filesystem::copy_file(fixture / "point_cloud" / "iteration_30000" / mlp, iteration / mlp);
  WriteScaffoldPly((iteration / "point_cloud.ply").string(), model);
  return folder;
}

// The checkpoint folder against the map file of the same model, baked with a
// synthetic per-neural-Gaussian uncertainty.
int BenchScaffold(const char* self, const ugs::GaussianCloud& cloud, int repeats) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("ugs-bench-map-file-scaffold-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::filesystem::path folder = MakeScaffoldFolder(cloud, dir);
  ugs::ScaffoldGsModel model;
  const double folder_load = TimeIt(repeats, [&] { model = ugs::ReadScaffoldCheckpoint(folder.string()); });
  const double folder_bytes = double(FolderBytes(folder));
  std::printf(
      "Scaffold-GS: %zu anchors x %d offsets (F %d); checkpoint folder (baseline): %.2f MB, load %.3f s (fresh "
      "process %.3f s)\n",
      model.num_anchors(), model.config.n_offsets, model.config.feat_dim, folder_bytes / 1e6, folder_load,
      ColdLoad(self, folder.string(), repeats));
  for (bool baked : {false, true}) {
    ugs::UncertaintyMap map;
    map.model = model;
    if (baked) {
      std::mt19937 random(9);
      std::lognormal_distribution<float> noise(-3.0f, 1.0f);
      for (std::size_t e = 0; e < model.num_neural_gaussians(); ++e) {
        map.uncertainty.push_back(noise(random));
        map.information.push_back(1.0f / map.uncertainty.back());
      }
    }
    const std::string path = (dir / (baked ? "baked.vdb" : "imported.vdb")).string();
    const double write = TimeIt(1, [&] { ugs::WriteMapFile(path, map); });
    ugs::UncertaintyMap loaded;
    const double load = TimeIt(repeats, [&] { loaded = ugs::ReadMapFile(path); });
    const bool exact = std::get<ugs::ScaffoldGsModel>(loaded.model) == model && loaded.uncertainty == map.uncertainty;
    const double bytes = double(std::filesystem::file_size(path));
    std::printf(
        "map file (%s, blosc): %.2f MB = %.2fx the folder, write %.3f s, load %.3f s (%.2fx the folder's; fresh "
        "process %.3f s), exact round trip: %s\n",
        baked ? "baked: + uncertainty and information per neural Gaussian" : "imported", bytes / 1e6,
        bytes / folder_bytes, write, load, load / folder_load, ColdLoad(self, path, repeats), exact ? "yes" : "NO");
  }
  std::filesystem::remove_all(dir);
  return 0;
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
  app.add_option("--load-once", load_once,
                 "only load this map (or Scaffold-GS folder) once and print the seconds (used for cold loads)");
  bool scaffold = false;
  app.add_flag("--scaffold", scaffold,
               "a Scaffold-GS map with the splat's means as anchors: checkpoint folder against map file");
  CLI11_PARSE(app, argc, argv);
  if (!load_once.empty()) {
    const bool folder = std::filesystem::is_directory(load_once);
    std::printf("%.4f\n", TimeIt(1, [&] {
      if (folder) ugs::ReadScaffoldCheckpoint(load_once);
      else ugs::ReadMapFile(load_once);
    }));
    return 0;
  }

  if (!std::filesystem::exists(splat)) {
    std::printf("skipped: %s not found (set UGS_SHARED_DATA to the shared data folder)\n", splat.c_str());
    return 0;
  }
  if (scaffold) return BenchScaffold(argv[0], ugs::ReadSplatFile(splat), repeats);
  const ugs::UncertaintyMap map = SyntheticMap(WithShDegree(ugs::ReadSplatFile(splat), sh_degree), splat);
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("ugs-bench-map-file-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);

  const std::string ply = (dir / "map.ply").string();
  ugs::WriteInriaPly(ply, Cloud(map));
  const double ply_bytes = static_cast<double>(std::filesystem::file_size(ply));
  const double ply_load = TimeIt(repeats, [&] { ugs::ReadInriaPly(ply); });
  std::printf("%zu Gaussians, SH degree %d, from %s\n", Cloud(map).size(), Cloud(map).sh_degree,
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
  for (std::size_t i = 0; i < Cloud(map).size(); ++i) {
    points.emplace_back(Cloud(map).means[3 * i], Cloud(map).means[3 * i + 1], Cloud(map).means[3 * i + 2]);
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
