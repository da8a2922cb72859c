// Scaffold-GS's MLPs, from the two layouts save_mlp_checkpoints writes:
//  - 'split': one torch.jit.trace(nn.Sequential(Linear, ReLU, Linear[, act]))
//    archive per MLP, whose data.pkl is the module tree: the Sequential's
//    attributes "0" and "2" are Linear objects with attributes weight / bias;
//    embedding_appearance.pt is the Embedding wrapper, attribute "embedding"
//    an nn.Embedding with weight [num_cameras, A].
//  - 'unite': checkpoints.pth, torch.save({'opacity_mlp': state_dict, ...}),
//    state dict keys "0.weight" "0.bias" "2.weight" "2.bias" and, for
//    'appearance', "embedding.weight".
// Tensors are found by these names only, never by their sizes; each shape is
// checked against the config before any element is read.
#include <filesystem>
#include <string_view>

#include "scaffold_parts.h"
#include "torch_archive.h"
#include "ugs/formats/error.h"

namespace ugs::scaffold {
namespace {

using pickle::Kind;
using pickle::Value;
using torch_archive::Archive;
using torch_archive::ShapeString;
using torch_archive::TensorRef;

// Expected shapes of one two-layer MLP and why (for messages).
struct MlpSpec {
  std::string name;            // "cov_mlp": file stem and unite key
  int in = 0, hidden = 0, out = 0;
  std::string in_reason;       // "feat_dim 32, add_cov_dist True"
  std::string out_reason;      // "n_offsets 10"
  const char* activation = nullptr;  // class of Sequential index 3, nullptr: none
};

const char* Bool(bool b) { return b ? "True" : "False"; }

std::vector<MlpSpec> Specs(const ScaffoldGsConfig& c) {
  const std::string f = "feat_dim " + std::to_string(c.feat_dim);
  const std::string k = "n_offsets " + std::to_string(c.n_offsets);
  std::vector<MlpSpec> specs = {
      {"opacity_mlp", c.opacity_input_dim(), c.feat_dim, c.n_offsets,
       f + ", add_opacity_dist " + Bool(c.add_opacity_dist), k, "Tanh"},
      {"cov_mlp", c.cov_input_dim(), c.feat_dim, 7 * c.n_offsets, f + ", add_cov_dist " + Bool(c.add_cov_dist), k,
       nullptr},
      {"color_mlp", c.color_input_dim(), c.feat_dim, 3 * c.n_offsets,
       f + ", add_color_dist " + Bool(c.add_color_dist) + ", appearance_dim " + std::to_string(c.appearance_dim), k,
       "Sigmoid"},
  };
  if (c.use_feat_bank)
    specs.push_back({"feature_bank_mlp", 4, c.feat_dim, 3, f + " and the 4 inputs (view direction, distance)",
                     "the feature bank's 3 levels", "Softmax"});
  return specs;
}

TwoLayerMlp* Target(const std::string& name, ScaffoldGsModel* model) {
  if (name == "opacity_mlp") return &model->opacity_mlp;
  if (name == "cov_mlp") return &model->cov_mlp;
  if (name == "color_mlp") return &model->color_mlp;
  return &model->feature_bank_mlp;
}

std::vector<float> ReadChecked(const Archive& archive, const Value* v, const std::string& field,
                               const std::vector<std::int64_t>& expected, const std::string& why) {
  if (v == nullptr) throw FormatError(archive.path(), field, "missing");
  const TensorRef t = torch_archive::ParseTensor(*v, archive.path(), field);
  if (!t.HasShape(expected))
    throw FormatError(archive.path(), field,
                      "shape " + t.ShapeString() + ", expected " + ShapeString(expected) + " for " + why);
  return archive.ReadFloats(t, field);
}

// field: "0" in a module file (tensors "0.weight", "0.bias"), "cov_mlp.0" in
// checkpoints.pth. The reasons name the config values the shapes follow from.
LinearLayer ReadLinear(const Archive& archive, const Value* weight, const Value* bias, const std::string& field,
                       int in, int out, const std::string& weight_why, const std::string& bias_why) {
  LinearLayer layer;
  layer.in = in;
  layer.out = out;
  layer.weight = ReadChecked(archive, weight, field + ".weight", {out, in}, weight_why);
  layer.bias = ReadChecked(archive, bias, field + ".bias", {out}, bias_why);
  return layer;
}

std::string HiddenWhy(const MlpSpec& s) { return "feat_dim " + std::to_string(s.hidden); }

LinearLayer ReadFirst(const Archive& archive, const Value* weight, const Value* bias, const std::string& field,
                      const MlpSpec& s) {
  return ReadLinear(archive, weight, bias, field, s.in, s.hidden, s.in_reason, HiddenWhy(s));
}

LinearLayer ReadSecond(const Archive& archive, const Value* weight, const Value* bias, const std::string& field,
                       const MlpSpec& s) {
  return ReadLinear(archive, weight, bias, field, s.hidden, s.out, s.out_reason + ", " + HiddenWhy(s), s.out_reason);
}

// A TorchScript module object of class torch.nn.modules.<module>.<cls>
// (the class path may carry a ___torch_mangle_N component).
bool IsModule(const Value* v, std::string_view module, std::string_view cls) {
  if (v == nullptr || v->kind != Kind::kCall) return false;
  constexpr std::string_view kModules = "__torch__.torch.nn.modules.";
  const std::string q = v->QualifiedName();
  const std::string_view name(q);
  return name.starts_with(kModules) && name.substr(kModules.size()).starts_with(module) &&
         name.size() > cls.size() && name.ends_with(cls) && name[name.size() - cls.size() - 1] == '.';
}

std::string ClassOf(const Value* v) {
  if (v == nullptr) return "absent";
  const std::string q = v->QualifiedName();
  return q.empty() ? v->Describe() : q;
}

const Value* ModuleAttribute(const Archive& archive, const Value& module, const std::string& name,
                             std::string_view kind, std::string_view cls) {
  const Value* child = module.Get(name);
  if (!IsModule(child, kind, cls))
    throw FormatError(archive.path(), name,
                      "Sequential index " + name + " is " + ClassOf(child) + ", expected torch.nn." + std::string(cls) +
                          " (Scaffold-GS's MLPs are Sequential(Linear, ReLU, Linear[, activation]))");
  return child;
}

TwoLayerMlp ReadModuleMlp(const Archive& archive, const MlpSpec& s) {
  const Value& root = archive.root();
  if (root.kind != Kind::kCall)
    throw FormatError(archive.path(), "data.pkl", "holds a " + root.Describe() + ", not a TorchScript module");
  const Value* first = ModuleAttribute(archive, root, "0", "linear", "Linear");
  ModuleAttribute(archive, root, "1", "activation", "ReLU");
  const Value* second = ModuleAttribute(archive, root, "2", "linear", "Linear");
  const Value* last = root.Get("3");
  if (s.activation != nullptr) {
    ModuleAttribute(archive, root, "3", "activation", s.activation);
  } else if (last != nullptr) {
    throw FormatError(archive.path(), "3", "Sequential index 3 is " + ClassOf(last) + ", expected none (" + s.name +
                                               " ends with its Linear layer)");
  }
  TwoLayerMlp mlp;
  mlp.hidden = ReadFirst(archive, first->Get("weight"), first->Get("bias"), "0", s);
  mlp.output = ReadSecond(archive, second->Get("weight"), second->Get("bias"), "2", s);
  return mlp;
}

TwoLayerMlp ReadStateDictMlp(const Archive& archive, const Value& dict, const MlpSpec& s) {
  TwoLayerMlp mlp;
  mlp.hidden = ReadFirst(archive, dict.Get("0.weight"), dict.Get("0.bias"), s.name + ".0", s);
  mlp.output = ReadSecond(archive, dict.Get("2.weight"), dict.Get("2.bias"), s.name + ".2", s);
  return mlp;
}

// nn.Embedding(num_cameras, A).weight; the row count is whatever the file
// holds (the number of training cameras), bounded by its storage.
void ReadEmbedding(const Archive& archive, const Value* weight, const std::string& field, ScaffoldGsModel* model) {
  const int a = model->config.appearance_dim;
  if (weight == nullptr) throw FormatError(archive.path(), field, "missing");
  const TensorRef t = torch_archive::ParseTensor(*weight, archive.path(), field);
  if (t.sizes.size() != 2 || t.sizes[1] != a || t.sizes[0] < 1 || t.sizes[0] > (1 << 24))
    throw FormatError(archive.path(), field,
                      "shape " + t.ShapeString() + ", expected [num_cameras, " + std::to_string(a) +
                          "] for appearance_dim " + std::to_string(a));
  model->appearance_embedding = archive.ReadFloats(t, field);
  model->num_appearance_embeddings = static_cast<int>(t.sizes[0]);
}

std::string Join(const std::string& folder, const std::string& name) { return folder + "/" + name; }

void RequireFile(const std::string& path, const std::string& why) {
  std::error_code error;
  if (!std::filesystem::exists(path, error)) throw FormatError(path, "file", "missing (" + why + ")");
}

}  // namespace

void ReadSplitMlps(const std::string& folder, ScaffoldGsModel* model, std::vector<std::string>* files) {
  for (const MlpSpec& s : Specs(model->config)) {
    const std::string path = Join(folder, s.name + ".pt");
    RequireFile(path, s.name == "feature_bank_mlp" ? "cfg_args has use_feat_bank True"
                                                   : "save_mlp_checkpoints writes it with every checkpoint");
    const Archive archive(path);
    *Target(s.name, model) = ReadModuleMlp(archive, s);
    files->push_back(path);
  }
  if (model->config.appearance_dim > 0) {
    const std::string path = Join(folder, "embedding_appearance.pt");
    RequireFile(path, "cfg_args has appearance_dim " + std::to_string(model->config.appearance_dim));
    const Archive archive(path);
    const Value& root = archive.root();
    const Value* embedding = IsModule(&root, "sparse", "Embedding") ? &root : root.Get("embedding");
    if (!IsModule(embedding, "sparse", "Embedding"))
      throw FormatError(path, "embedding",
                        "is " + ClassOf(embedding) + ", expected torch.nn.Embedding (scene/embedding.py's wrapper)");
    ReadEmbedding(archive, embedding->Get("weight"), "embedding.weight", model);
    files->push_back(path);
  }
}

void ReadUniteMlps(const std::string& path, ScaffoldGsModel* model) {
  const Archive archive(path);
  const Value& root = archive.root();
  if (root.kind != Kind::kDict)
    throw FormatError(path, "data.pkl", "holds a " + root.Describe() + ", not a dict of state dicts");
  auto state_dict = [&](const std::string& key, const std::string& why) -> const Value& {
    const Value* dict = root.Get(key);
    if (dict == nullptr) throw FormatError(path, key, "missing (" + why + ")");
    if (dict->kind != Kind::kDict) throw FormatError(path, key, "is a " + dict->Describe() + ", not a state dict");
    return *dict;
  };
  for (const MlpSpec& s : Specs(model->config)) {
    const std::string why = s.name == "feature_bank_mlp" ? "cfg_args has use_feat_bank True"
                                                         : "save_mlp_checkpoints(mode='unite') writes it";
    *Target(s.name, model) = ReadStateDictMlp(archive, state_dict(s.name, why), s);
  }
  if (model->config.appearance_dim > 0) {
    const Value& dict =
        state_dict("appearance", "cfg_args has appearance_dim " + std::to_string(model->config.appearance_dim));
    ReadEmbedding(archive, dict.Get("embedding.weight"), "appearance.embedding.weight", model);
  }
}

}  // namespace ugs::scaffold
