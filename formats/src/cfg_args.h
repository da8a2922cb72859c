// Scaffold-GS's cfg_args: train.py writes str(Namespace(**vars(args))), the
// repr of an argparse Namespace, e.g.
//   Namespace(sh_degree=3, feat_dim=32, source_path='/data/x', use_feat_bank=False, ...)
// This parses the whole repr as Python literals (strings with either quote and
// escapes, ints, floats incl. inf/nan, True/False/None, lists, tuples, dicts,
// sets and calls such as PosixPath('...')), then picks the fields the model
// needs. Internal to ugs_formats_scaffold.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "ugs/formats/scaffold_gs.h"

namespace ugs::cfg_args {

struct Literal {
  enum class Kind { kNone, kBool, kInt, kBigInt, kFloat, kString, kList, kTuple, kDict, kSet, kCall, kOpaque };
  Kind kind = Kind::kNone;
  bool boolean = false;
  std::int64_t integer = 0;
  double real = 0.0;
  std::string text;             // kString: the decoded value; kBigInt, kCall, kOpaque: the source text
  std::vector<Literal> items;   // kList, kTuple, kSet, kCall arguments; kDict: key, value, key, value, ...

  // "an integer", "a string", ... for messages.
  std::string TypeName() const;
};

// The Namespace's keyword arguments in order. Throws FormatError(file, ...)
// naming the character offset of a syntax error, or a repeated key.
std::vector<std::pair<std::string, Literal>> ParseNamespace(std::string_view text, const std::string& file);

// feat_dim, n_offsets, voxel_size, appearance_dim, use_feat_bank and the
// add_*_dist flags from a parsed Namespace; a missing key or a value of the
// wrong type or range is a FormatError(file, key, ...).
ScaffoldGsConfig ConfigFromNamespace(const std::vector<std::pair<std::string, Literal>>& args,
                                     const std::string& file);

// Reads and parses the file at path.
ScaffoldGsConfig ReadCfgArgs(const std::string& path);

}  // namespace ugs::cfg_args
