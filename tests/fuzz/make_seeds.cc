// Writes the seed corpora of the fuzz targets that the project's own writers
// can produce (tests/fuzz/corpus/<target>/; the rest come from
// make_seeds.py and the test fixtures). Small inputs on purpose: a fuzzer
// mutates a 2 KB file far faster than a 2 MB one.
//
//   build-fuzz/tests/fuzz/make_seeds tests/fuzz/corpus
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include "ugs/formats/camera_set.h"
#include "ugs/formats/image.h"
#include "ugs/formats/map_file.h"
#include "ugs/formats/queries.h"
#include "ugs/formats/results.h"
#include "ugs/formats/splat_io.h"

namespace fs = std::filesystem;
using namespace ugs;

namespace {

GaussianCloud SmallCloud(int sh_degree, int n) {
  GaussianCloud cloud;
  cloud.sh_degree = sh_degree;
  cloud.resize(n);
  for (int i = 0; i < n; ++i) {
    for (int d = 0; d < 3; ++d) {
      cloud.means[3 * i + d] = 0.25f * float(i + d);
      cloud.log_scales[3 * i + d] = -2.f - 0.1f * float(d);
    }
    cloud.rotations[4 * i] = 1.f;
    cloud.opacity_logits[i] = 0.5f * float(i);
  }
  for (std::size_t k = 0; k < cloud.sh.size(); ++k) cloud.sh[k] = 0.01f * float(k % 17);
  return cloud;
}

PinholeCamera SmallCamera() {
  PinholeCamera camera;
  camera.width = 8;
  camera.height = 6;
  camera.fx = camera.fy = 7;
  camera.cx = 3.5;
  camera.cy = 2.5;
  return camera;
}

Rigid3d Pose(double angle) {
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitY())), Eigen::Vector3d(0.1, 0, 1));
}

std::string Slurp(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

void Spit(const fs::path& path, const std::string& bytes) {
  fs::create_directories(path.parent_path());
  std::ofstream(path, std::ios::binary) << bytes;
}

// fuzz_map_file seals its input itself: the seeds are the OpenVDB content.
void MapSeeds(const fs::path& out) {
  const fs::path dir = out / "map_file";
  fs::create_directories(dir);
  int index = 0;
  for (const MapCompression compression : {MapCompression::kNone, MapCompression::kBlosc, MapCompression::kZip}) {
    UncertaintyMap map;
    GaussianCloud cloud = SmallCloud(index == 1 ? 1 : 0, 3);
    map.uncertainty.assign(cloud.size(), 0.5f);
    if (index == 2) map.information.assign(cloud.size(), 2.f);
    map.model = std::move(cloud);
    map.provenance.source = "seed";
    const fs::path path = dir / ("tmp.vdb");
    WriteMapFile(path.string(), map, {compression});
    const std::string bytes = Slurp(path);
    fs::remove(path);
    Spit(dir / ("map" + std::to_string(index++) + ".vdb"), bytes.substr(0, bytes.size() - 20));
  }
}

void ImageSeeds(const fs::path& out) {
  fs::create_directories(out / "exr");
  std::vector<float> values(4 * 3);
  for (std::size_t i = 0; i < values.size(); ++i) values[i] = std::sin(float(i));
  WriteExr((out / "exr/two_channels.exr").string(), 4, 3, {{"Y", values}, {"Z", values}});
  WriteExr((out / "exr/one_channel.exr").string(), 4, 3, {{"uncertainty", values}});
  fs::create_directories(out / "png");
  for (const int channels : {1, 3, 4}) {
    Image image(5, 3, channels);
    for (std::size_t i = 0; i < image.data.size(); ++i) image.data[i] = float(i % 7) / 7.f;
    WritePng((out / ("png/c" + std::to_string(channels) + ".png")).string(), image);
  }
}

void CameraSeeds(const fs::path& out) {
  CameraSet set;
  for (int i = 0; i < 2; ++i) {
    PosedImage image;
    image.name = "images/frame_" + std::to_string(i) + ".png";
    image.camera = SmallCamera();
    if (i == 1) image.camera.distortion.k1 = 0.01;
    image.cam_from_world = Pose(0.1 * i);
    set.images.push_back(image);
  }
  set.points3D_in_world = {{0, 0, 2}, {0.5, -0.25, 3}};
  set.points3D_rgb = {{1, 0, 0}, {0, 0.5, 1}};
  fs::create_directories(out / "transforms_json");
  WriteTransformsJson((out / "transforms_json/transforms.json").string(), set);

  // COLMAP text: the three files joined by NUL bytes (fuzz_colmap.h).
  const fs::path colmap = out / "colmap_tmp";
  fs::create_directories(colmap);
  WriteColmapModelText(colmap.string(), set);
  const std::string joined = Slurp(colmap / "cameras.txt") + '\0' + Slurp(colmap / "images.txt") + '\0' +
                             Slurp(colmap / "points3D.txt");
  fs::remove_all(colmap);
  Spit(out / "colmap_text/model.txt", joined);

  fs::create_directories(out / "camera_json");
  WriteCameraJson((out / "camera_json/CAMERA.json").string(), {set.images[1].camera, Pose(0.2)});
  WriteCameraJson((out / "camera_json/plain.json").string(), {SmallCamera(), Pose(0)});

  QuerySet queries;
  for (int i = 0; i < 2; ++i) {
    Query query;
    query.name = "q" + std::to_string(i);
    query.image_path = "q" + std::to_string(i) + ".png";
    query.camera = SmallCamera();
    query.priors.push_back({Pose(0.05), "ace"});
    if (i == 1) query.ground_truth = Pose(0.01);
    queries.queries.push_back(query);
  }
  fs::create_directories(out / "queries");
  WriteQueries((out / "queries/Q.json").string(), queries);

  ResultSet results;
  results.config = "default";
  results.map = "map.vdb";
  results.seed = 7;
  results.threads = 2;
  results.total_seconds = 1.5;
  for (int i = 0; i < 2; ++i) {
    QueryResult result;
    result.name = "q" + std::to_string(i);
    result.status = i == 0 ? QueryStatus::kOk : QueryStatus::kFailed;
    result.reason = i == 0 ? "" : "too few inliers";
    result.cam_from_world = Pose(0.02);
    result.num_inliers = 40 * (1 - i);
    if (i == 0) result.covariance = Eigen::Matrix<double, 6, 6>::Identity() * 1e-4;
    result.stage_times = {{"render", 1.25}, {"match", 2.5}, {"pnp", 0.5}};
    result.prior_index = i == 0 ? 0 : -1;
    result.score = 0.75;
    results.results.push_back(result);
  }
  fs::create_directories(out / "results");
  WriteResults((out / "results/R.json").string(), results);
}

void PlySeeds(const fs::path& out) {
  fs::create_directories(out / "ply_inria");
  WriteInriaPly((out / "ply_inria/sh0.ply").string(), SmallCloud(0, 3));
  WriteInriaPly((out / "ply_inria/sh1.ply").string(), SmallCloud(1, 2));
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: make_seeds <corpus folder>\n");
    return 2;
  }
  const fs::path out = argv[1];
  MapSeeds(out);
  ImageSeeds(out);
  CameraSeeds(out);
  PlySeeds(out);
  return 0;
}
