// A Python pickle reader for what torch.save and TorchScript's pickler write
// (data.pkl of a .pt/.pth zip archive; protocol 2, plus the other protocols'
// common opcodes). It never imports or calls anything: GLOBAL yields a name,
// REDUCE / NEWOBJ record the call, BUILD records the state and BINPERSID the
// persistent id, so the result is an inert object graph that the caller
// interprets (torch_archive.h). Internal to ugs_formats_scaffold.
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace ugs::pickle {

// Caps on the machine (docs/formats.md): the stack (DUP and GET push without
// consuming input, so the stack is not bounded by one node per byte), the
// mark stack and the memo. The largest TorchScript data.pkl of the fixtures
// uses a few hundred of each; data.pkl itself is capped by torch_archive.
inline constexpr std::size_t kMaxStackDepth = std::size_t{1} << 20;
inline constexpr std::size_t kMaxMarks = std::size_t{1} << 16;
inline constexpr std::size_t kMaxMemoEntries = std::size_t{1} << 20;

enum class Kind {
  kNone,
  kBool,
  kInt,
  kFloat,
  kString,        // str (UTF-8 bytes as stored)
  kBytes,         // bytes, bytearray, protocol-0/1 byte strings
  kTuple,
  kList,
  kDict,          // dict and collections.OrderedDict (REDUCE with no arguments)
  kSet,           // set and frozenset
  kGlobal,        // module + name (GLOBAL, STACK_GLOBAL)
  kCall,          // REDUCE / NEWOBJ / OBJ / INST: callable(*args), then BUILD(state)
  kPersistentId,  // PERSID / BINPERSID: args holds the id
};

// One node of the object graph. Nodes are owned by their Document and point
// at each other (memo references share nodes, so the graph is a DAG or, in a
// hostile file, may even be cyclic: walk it along known paths only).
struct Value {
  Kind kind = Kind::kNone;
  bool boolean = false;
  std::int64_t integer = 0;
  double real = 0.0;
  std::string text;     // kString, kBytes
  std::string module;   // kGlobal
  std::string name;     // kGlobal
  std::vector<const Value*> items;                             // kTuple, kList, kSet; kCall: APPENDs
  std::vector<std::pair<const Value*, const Value*>> entries;  // kDict; kCall: SETITEMs
  const Value* callable = nullptr;  // kCall: the kGlobal called
  const Value* args = nullptr;      // kCall: the argument tuple; kPersistentId: the id
  const Value* state = nullptr;     // kCall, kDict: BUILD's argument (nullptr without BUILD)

  bool IsGlobal(std::string_view module_name, std::string_view global_name) const;
  // "module.name" of a kGlobal, the callable's of a kCall, else "".
  std::string QualifiedName() const;
  // kDict: the entry whose key is the string key. kCall: the same lookup in
  // its state dict (a TorchScript object's attributes). nullptr otherwise.
  const Value* Get(std::string_view key) const;
  // "None", "int", "str", "tuple", "torch._utils._rebuild_tensor_v2(...)", ... for messages.
  std::string Describe() const;
};

// Owns the nodes. Movable (a deque's move keeps its nodes in place), not
// copyable: a copy's nodes would point into the original.
class Document {
 public:
  Document() = default;
  Document(Document&&) = default;
  Document& operator=(Document&&) = default;
  Document(const Document&) = delete;
  Document& operator=(const Document&) = delete;

  const Value& root() const { return *root_; }

 private:
  friend class Machine;
  std::deque<Value> values_;  // stable addresses while the machine appends
  const Value* root_ = nullptr;
};

// Runs the machine over bytes up to STOP. Any malformed input (an unknown or
// unsupported opcode, a truncated argument, a stack or memo error, no STOP) is
// a FormatError(file, field, "... at byte N") naming the opcode; field is the
// pickle's name inside its archive (e.g. "cov_mlp/data.pkl").
Document Parse(std::string_view bytes, const std::string& file, const std::string& field);

}  // namespace ugs::pickle
