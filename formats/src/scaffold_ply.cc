// Scaffold-GS's point_cloud.ply (GaussianModel.save_ply): one vertex per
// anchor, x y z nx ny nz f_offset_0..3k-1 f_anchor_feat_0..F-1 opacity
// scale_0..5 rot_0..3. f_offset is channel-major: f_offset_{c*k+j} is offset
// j's coordinate c (save_ply flattens _offset.transpose(1, 2)).
#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <sstream>

#include "ply_header.h"
#include "scaffold_parts.h"
#include "ugs/formats/error.h"

namespace ugs::scaffold {
namespace {

struct Group {
  const char* prefix;  // load_ply_sparse_gaussian's startswith() test
  const char* label;   // for messages: "f_offset_*"
  std::vector<std::pair<unsigned, const ply::Property*>> members;  // (suffix, property)
};

// One file property copied to dst[i * stride] for anchor i.
struct Field {
  const ply::Property* property;
  float* dst;
  std::size_t stride;
};

unsigned NumericSuffix(const ply::Property& p, const std::string& file) {
  const std::size_t underscore = p.name.rfind('_');
  const std::string_view suffix =
      underscore == std::string::npos ? std::string_view() : std::string_view(p.name).substr(underscore + 1);
  unsigned value = 0;
  const auto [end, ec] = std::from_chars(suffix.data(), suffix.data() + suffix.size(), value);
  if (suffix.empty() || ec != std::errc() || end != suffix.data() + suffix.size())
    throw FormatError(file, "element vertex property " + p.name,
                      "has no numeric suffix after its last '_' (load_ply_sparse_gaussian sorts by it)");
  return value;
}

void Collect(const ply::Element& vertex, std::vector<Group>* groups, const std::string& file) {
  for (const ply::Property& p : vertex.properties) {
    for (Group& g : *groups) {
      if (!std::string_view(p.name).starts_with(g.prefix)) continue;
      g.members.emplace_back(NumericSuffix(p, file), &p);
      break;
    }
  }
  for (Group& g : *groups) {
    std::sort(g.members.begin(), g.members.end(),
              [](const auto& a, const auto& b) { return a.first < b.first; });
    for (std::size_t i = 1; i < g.members.size(); ++i)
      if (g.members[i].first == g.members[i - 1].first)
        throw FormatError(file, "element vertex property " + g.members[i].second->name,
                          "has the same numeric suffix as " + g.members[i - 1].second->name);
  }
}

void CheckCount(const Group& g, std::size_t expected, const std::string& why, const std::string& file) {
  if (g.members.size() == expected) return;
  throw FormatError(file, std::string("element vertex properties ") + g.label,
                    std::to_string(g.members.size()) + " properties, expected " + std::to_string(expected) + " (" +
                        why + ")");
}

const ply::Property& Required(const ply::Element& vertex, const char* name, const std::string& file) {
  const ply::Property* p = vertex.Find(name);
  if (p == nullptr)
    throw FormatError(file, std::string("element vertex property ") + name,
                      "missing (Scaffold-GS layout: x y z nx ny nz f_offset_* f_anchor_feat_* opacity scale_0..5 "
                      "rot_0..3)");
  return *p;
}

void Fill(const ply::ElementData& data, const std::vector<Field>& fields, const std::string& file) {
  for (std::size_t i = 0; i < data.count; ++i) {
    for (const Field& f : fields) {
      const double value = ply::ReadProperty<double>(data, i, *f.property);
      if (!(std::fabs(value) <= ply::kMaxPlausibleMagnitude)) {
        std::ostringstream message;
        message << "value " << value << " at vertex " << i << " is "
                << (std::isfinite(value) ? "implausibly large" : "not finite");
        throw FormatError(file, "element vertex property " + f.property->name, message.str());
      }
      f.dst[i * f.stride] = static_cast<float>(value);
    }
  }
}

}  // namespace

void ReadAnchorPly(const std::string& path, ScaffoldGsModel* model) {
  std::error_code error;
  if (!std::filesystem::is_regular_file(path, error))
    throw FormatError(path, "file", "missing (GaussianModel.save_ply writes it with every checkpoint)");
  const ply::FileBytes bytes = ply::ReadFileBytes(path);
  const ply::Header header = ply::ParseHeader(bytes, path);
  const ply::Element* vertex = header.Find("vertex");
  if (vertex == nullptr) throw FormatError(path, "element vertex", "missing (no anchors in this PLY)");

  const ScaffoldGsConfig& c = model->config;
  const std::size_t k = c.n_offsets, f = c.feat_dim;
  std::vector<Group> groups = {{"f_offset", "f_offset_*", {}},
                               {"f_anchor_feat", "f_anchor_feat_*", {}},
                               {"scale_", "scale_*", {}},
                               {"rot", "rot_*", {}}};
  Collect(*vertex, &groups, path);
  CheckCount(groups[0], 3 * k, "3 x n_offsets " + std::to_string(k) + " in cfg_args", path);
  CheckCount(groups[1], f, "feat_dim " + std::to_string(f) + " in cfg_args", path);
  CheckCount(groups[2], 6, "3 offset log-scales and 3 Gaussian log-scales", path);
  CheckCount(groups[3], 4, "a quaternion", path);

  const ply::Body body(header, bytes, path);  // checks the counts against the file size
  const ply::ElementData& data = *body.Find("vertex");
  if (data.count == 0) throw FormatError(path, "element vertex", "0 anchors");
  const std::size_t n = data.count;
  model->anchors.resize(3 * n);
  model->offsets.resize(3 * k * n);
  model->features.resize(f * n);
  model->scalings.resize(6 * n);
  model->rotations.resize(4 * n);
  model->opacity_logits.resize(n);

  std::vector<Field> fields;
  for (int d = 0; d < 3; ++d)
    fields.push_back({&Required(*vertex, d == 0 ? "x" : d == 1 ? "y" : "z", path), model->anchors.data() + d, 3});
  fields.push_back({&Required(*vertex, "opacity", path), model->opacity_logits.data(), 1});
  for (std::size_t m = 0; m < 3 * k; ++m) {  // m = c * k + j
    const std::size_t c_index = m / k, j = m % k;
    fields.push_back({groups[0].members[m].second, model->offsets.data() + j * 3 + c_index, 3 * k});
  }
  for (std::size_t m = 0; m < f; ++m) fields.push_back({groups[1].members[m].second, model->features.data() + m, f});
  for (std::size_t m = 0; m < 6; ++m) fields.push_back({groups[2].members[m].second, model->scalings.data() + m, 6});
  for (std::size_t m = 0; m < 4; ++m) fields.push_back({groups[3].members[m].second, model->rotations.data() + m, 4});
  // File order keeps the record reads sequential.
  std::sort(fields.begin(), fields.end(),
            [](const Field& a, const Field& b) { return a.property->offset < b.property->offset; });
  Fill(data, fields, path);
}

}  // namespace ugs::scaffold
