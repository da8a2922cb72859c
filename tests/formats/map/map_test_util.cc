#include "formats/map/map_test_util.h"

#include <unistd.h>

#include <Eigen/Geometry>
#include <atomic>
#include <cmath>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>

namespace ugs::test {
namespace {

constexpr std::string_view kSealMagic = "UGSMAPCK";
constexpr std::size_t kSealBytes = 20;

void AppendLe(std::string& out, std::uint64_t value, int bytes) {
  for (int i = 0; i < bytes; ++i) out.push_back(static_cast<char>((value >> (8 * i)) & 0xff));
}

// Bitwise CRC-32 (IEEE, reflected): the checksum zlib's crc32 computes.
std::uint32_t Crc32(std::string_view data) {
  std::uint32_t crc = 0xffffffffu;
  for (unsigned char byte : data) {
    crc ^= byte;
    for (int bit = 0; bit < 8; ++bit) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
  }
  return ~crc;
}

}  // namespace

MapTempDir::MapTempDir() {
  static std::atomic<int> counter{0};
  dir_ = std::filesystem::temp_directory_path() /
         ("ugs-map-test-" + std::to_string(getpid()) + "-" + std::to_string(counter++));
  std::filesystem::create_directories(dir_);
}

MapTempDir::~MapTempDir() {
  std::error_code ignored;
  std::filesystem::remove_all(dir_, ignored);
}

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + path);
  std::ostringstream bytes;
  bytes << in.rdbuf();
  return bytes.str();
}

void WriteBytes(const std::string& path, std::string_view bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!out) throw std::runtime_error("cannot write " + path);
}

UncertaintyMap RandomMap(std::size_t n, int sh_degree, std::uint32_t seed, bool with_information) {
  std::mt19937 rng(seed);
  auto uniform = [&rng](float lo, float hi) { return std::uniform_real_distribution<float>(lo, hi)(rng); };
  UncertaintyMap map;
  GaussianCloud& cloud = Cloud(map);
  cloud.sh_degree = sh_degree;
  cloud.resize(n);
  for (float& v : cloud.means) v = uniform(-5.0f, 5.0f);
  for (float& v : cloud.log_scales) v = uniform(-6.0f, -1.0f);
  for (float& v : cloud.rotations) v = uniform(-1.0f, 1.0f);
  for (float& v : cloud.opacity_logits) v = uniform(-4.0f, 4.0f);
  for (float& v : cloud.sh) v = uniform(-1.5f, 1.5f);
  for (std::size_t i = 0; i < n; ++i) {
    map.uncertainty.push_back(uniform(0.01f, 1.0f));
    if (with_information) map.information.push_back(1.0f / map.uncertainty.back());
  }
  return map;
}

namespace {

LinearLayer RandomLayer(int in, int out, std::mt19937& rng) {
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  LinearLayer layer;
  layer.in = in;
  layer.out = out;
  for (int i = 0; i < in * out; ++i) layer.weight.push_back(u(rng));
  for (int i = 0; i < out; ++i) layer.bias.push_back(u(rng));
  return layer;
}

TwoLayerMlp RandomMlp(int in, int hidden, int out, std::mt19937& rng) {
  TwoLayerMlp mlp;
  mlp.hidden = RandomLayer(in, hidden, rng);
  mlp.output = RandomLayer(hidden, out, rng);
  return mlp;
}

}  // namespace

UncertaintyMap RandomScaffoldMap(std::size_t n, const ScaffoldGsConfig& config, std::uint32_t seed,
                                 bool with_uncertainty) {
  std::mt19937 rng(seed);
  auto uniform = [&rng](float lo, float hi) { return std::uniform_real_distribution<float>(lo, hi)(rng); };
  ScaffoldGsModel m;
  m.config = config;
  const int k = config.n_offsets, f = config.feat_dim;
  for (std::size_t i = 0; i < 3 * n; ++i) m.anchors.push_back(uniform(-3.0f, 3.0f));
  for (std::size_t i = 0; i < 3 * n * k; ++i) m.offsets.push_back(uniform(-2.0f, 2.0f));
  for (std::size_t i = 0; i < n * f; ++i) m.features.push_back(uniform(-1.0f, 1.0f));
  for (std::size_t i = 0; i < 6 * n; ++i) m.scalings.push_back(uniform(-5.0f, -2.0f));
  for (std::size_t i = 0; i < 4 * n; ++i) m.rotations.push_back(uniform(-1.0f, 1.0f));
  for (std::size_t i = 0; i < n; ++i) m.opacity_logits.push_back(uniform(-3.0f, 3.0f));
  m.opacity_mlp = RandomMlp(config.opacity_input_dim(), f, k, rng);
  m.cov_mlp = RandomMlp(config.cov_input_dim(), f, 7 * k, rng);
  m.color_mlp = RandomMlp(config.color_input_dim(), f, 3 * k, rng);
  if (config.use_feat_bank) m.feature_bank_mlp = RandomMlp(4, f, 3, rng);
  if (config.appearance_dim > 0) {
    m.num_appearance_embeddings = 5;
    for (int i = 0; i < 5 * config.appearance_dim; ++i) m.appearance_embedding.push_back(uniform(-1.0f, 1.0f));
  }
  UncertaintyMap map;
  map.model = std::move(m);
  if (with_uncertainty) {
    for (std::size_t i = 0; i < n * k; ++i) {
      map.uncertainty.push_back(uniform(0.01f, 1.0f));
      map.information.push_back(1.0f / map.uncertainty.back());
    }
  }
  return map;
}

MapProvenance FullProvenance() {
  MapProvenance p;
  p.source = "/data/scenes/chess/point_cloud.ply";
  p.source_format = "inria-ply";
  p.num_views = 1234;
  p.cameras = "/data/scenes/chess/transforms_train.json";
  p.parameter_set = "mean,log_scale";
  p.output = "rgb+depth";
  p.lambda = 1e-6;
  p.uncertainty_definition = "variance 1 / (tr(G) + lambda)\nover mean and log_scale, \xc2\xb5m units";
  p.created_by = "ugs-map 0.1.0";
  p.created_at = "2025-01-02T03:04:05Z";
  return p;
}

std::string Sealed(std::string_view content) {
  std::string bytes(content);
  bytes += kSealMagic;
  AppendLe(bytes, content.size(), 8);
  AppendLe(bytes, Crc32(content), 4);
  return bytes;
}

std::string Unsealed(const std::string& path) {
  std::string bytes = ReadBytes(path);
  if (bytes.size() < kSealBytes || bytes.compare(bytes.size() - kSealBytes, kSealMagic.size(), kSealMagic) != 0) {
    throw std::runtime_error(path + " is not sealed");
  }
  bytes.resize(bytes.size() - kSealBytes);
  return bytes;
}

RetrievalIndex RandomRetrievalIndex(std::size_t n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0, 1);
  RetrievalIndex index;
  index.recipe = kVladRootSiftRecipe;
  index.source = "photos";
  index.working_width = 320;
  index.num_words = 3;
  index.feature_dim = 4;
  for (int i = 0; i < 12; ++i) index.vocabulary.push_back(static_cast<float>(normal(rng)));
  for (std::size_t v = 0; v < n; ++v) {
    RetrievalView view;
    view.name = "images/view_" + std::to_string(v) + ".jpg";
    view.camera.width = 640 + static_cast<int>(v);
    view.camera.height = 480;
    view.camera.fx = 500 + normal(rng);
    view.camera.fy = 501 + normal(rng);
    view.camera.cx = 319.5 + normal(rng);
    view.camera.cy = 239.5 + normal(rng);
    view.cam_from_world = Rigid3d(Eigen::Quaterniond(normal(rng), normal(rng), normal(rng), normal(rng)),
                                  Eigen::Vector3d(normal(rng), normal(rng), 10 * normal(rng)));
    index.views.push_back(view);
    std::vector<float> d(12);
    double norm = 0;
    for (float& x : d) norm += std::pow(x = static_cast<float>(normal(rng)), 2);
    for (float& x : d) index.descriptors.push_back(static_cast<float>(x / std::sqrt(norm)));
  }
  return index;
}

}  // namespace ugs::test
