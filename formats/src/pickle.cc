#include "pickle.h"

#include <bit>
#include <charconv>
#include <cstdio>
#include <cstring>
#include <unordered_map>

#include "ugs/formats/error.h"

namespace ugs::pickle {
namespace {

// Opcode bytes (Python's Lib/pickletools.py names them).
enum Op : unsigned char {
  kMark = '(', kStop = '.', kPop = '0', kPopMark = '1', kDup = '2', kFloat = 'F', kInt = 'I',
  kBinInt = 'J', kBinInt1 = 'K', kLong = 'L', kBinInt2 = 'M', kNone = 'N', kPersId = 'P',
  kBinPersId = 'Q', kReduce = 'R', kString = 'S', kBinString = 'T', kShortBinString = 'U',
  kUnicode = 'V', kBinUnicode = 'X', kAppend = 'a', kBuild = 'b', kGlobal = 'c', kDict = 'd',
  kEmptyDict = '}', kAppends = 'e', kGet = 'g', kBinGet = 'h', kInst = 'i', kLongBinGet = 'j',
  kList = 'l', kEmptyList = ']', kObj = 'o', kPut = 'p', kBinPut = 'q', kLongBinPut = 'r',
  kSetItem = 's', kTuple = 't', kEmptyTuple = ')', kSetItems = 'u', kBinFloat = 'G',
  kBinBytes = 'B', kShortBinBytes = 'C',
  kProto = 0x80, kNewObj = 0x81, kExt1 = 0x82, kExt2 = 0x83, kExt4 = 0x84, kTuple1 = 0x85,
  kTuple2 = 0x86, kTuple3 = 0x87, kNewTrue = 0x88, kNewFalse = 0x89, kLong1 = 0x8a, kLong4 = 0x8b,
  kShortBinUnicode = 0x8c, kBinUnicode8 = 0x8d, kBinBytes8 = 0x8e, kEmptySet = 0x8f,
  kAddItems = 0x90, kFrozenSet = 0x91, kNewObjEx = 0x92, kStackGlobal = 0x93, kMemoize = 0x94,
  kFrame = 0x95, kByteArray8 = 0x96, kNextBuffer = 0x97, kReadonlyBuffer = 0x98,
};

std::string Hex(unsigned value) {
  char buffer[8];
  std::snprintf(buffer, sizeof buffer, "0x%02x", value);
  return buffer;
}

const char* KindName(Kind kind) {
  switch (kind) {
    case Kind::kNone: return "None";
    case Kind::kBool: return "bool";
    case Kind::kInt: return "int";
    case Kind::kFloat: return "float";
    case Kind::kString: return "str";
    case Kind::kBytes: return "bytes";
    case Kind::kTuple: return "tuple";
    case Kind::kList: return "list";
    case Kind::kDict: return "dict";
    case Kind::kSet: return "set";
    case Kind::kGlobal: return "global";
    case Kind::kCall: return "object";
    case Kind::kPersistentId: return "persistent id";
  }
  return "?";
}

}  // namespace

// The virtual machine: a stack, a stack of marks (Python's metastack) and the
// memo. Every push allocates one node, so memory is bounded by the input size.
class Machine {
 public:
  Machine(std::string_view bytes, const std::string& file, const std::string& field)
      : bytes_(bytes), file_(file), field_(field) {}

  Document Run() {
    while (true) {
      if (pos_ >= bytes_.size()) Fail("ends without STOP");
      op_offset_ = pos_;
      op_ = static_cast<unsigned char>(bytes_[pos_++]);
      if (op_ == kStop) break;
      if (!(Scalars() || Strings() || Containers() || Memo() || Objects() || Framing())) Unknown();
    }
    if (stack_.empty()) Fail("STOP with an empty stack");
    doc_.root_ = stack_.back();
    return std::move(doc_);
  }

 private:
  [[noreturn]] void Fail(const std::string& what) const {
    throw FormatError(file_, field_, "pickle " + what + " at byte " + std::to_string(op_offset_));
  }
  [[noreturn]] void Unknown() const {
    const bool known = op_ == kExt1 || op_ == kExt2 || op_ == kExt4 || op_ == kNextBuffer || op_ == kReadonlyBuffer;
    throw FormatError(file_, field_,
                      std::string(known ? "unsupported" : "unknown") + " pickle opcode " + Hex(op_) + " at byte " +
                          std::to_string(op_offset_));
  }

  // --- input ---
  std::string_view Take(std::uint64_t n) {
    if (n > bytes_.size() - pos_) Fail("opcode " + Hex(op_) + " argument runs past the end (truncated)");
    std::string_view out = bytes_.substr(pos_, n);
    pos_ += n;
    return out;
  }
  std::uint64_t Unsigned(int n) {
    const std::string_view b = Take(n);
    std::uint64_t v = 0;
    for (int i = n - 1; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(b[i]);
    return v;
  }
  std::string_view Line() {
    const std::size_t end = bytes_.find('\n', pos_);
    if (end == std::string_view::npos) Fail("opcode " + Hex(op_) + " text argument has no newline (truncated)");
    std::string_view out = bytes_.substr(pos_, end - pos_);
    pos_ = end + 1;
    return out;
  }
  std::int64_t TextInteger(std::string_view text) {
    if (!text.empty() && text.back() == 'L') text.remove_suffix(1);  // protocol-0 LONG
    std::int64_t v = 0;
    const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
    if (ec != std::errc() || end != text.data() + text.size())
      Fail("integer \"" + std::string(text) + "\" is not a 64-bit integer");
    return v;
  }

  // --- stack ---
  Value* New(Kind kind) {
    Value& v = doc_.values_.emplace_back();
    v.kind = kind;
    return &v;
  }
  void Push(Value* v) {
    if (stack_.size() >= kMaxStackDepth) Fail("stack deeper than " + std::to_string(kMaxStackDepth) + " entries");
    stack_.push_back(v);
  }
  Value* Pop() {
    if (stack_.size() <= (marks_.empty() ? 0 : marks_.back())) Fail("stack underflow (opcode " + Hex(op_) + ")");
    Value* v = stack_.back();
    stack_.pop_back();
    return v;
  }
  Value* Top() {
    if (stack_.size() <= (marks_.empty() ? 0 : marks_.back())) Fail("stack underflow (opcode " + Hex(op_) + ")");
    return stack_.back();
  }
  std::vector<Value*> PopMark() {
    if (marks_.empty()) Fail("opcode " + Hex(op_) + " without a MARK");
    std::vector<Value*> items(stack_.begin() + static_cast<std::ptrdiff_t>(marks_.back()), stack_.end());
    stack_.resize(marks_.back());
    marks_.pop_back();
    return items;
  }
  Value* MakeTuple(std::vector<Value*> items) {
    Value* t = New(Kind::kTuple);
    t->items.assign(items.begin(), items.end());
    return t;
  }

  // --- opcode groups; each returns false when op_ is not one of its own ---
  bool Scalars() {
    switch (op_) {
      case kNone: Push(New(Kind::kNone)); return true;
      case kNewTrue: case kNewFalse: {
        Value* v = New(Kind::kBool);
        v->boolean = op_ == kNewTrue;
        Push(v);
        return true;
      }
      case kBinInt: PushInt(static_cast<std::int32_t>(Unsigned(4))); return true;
      case kBinInt1: PushInt(static_cast<std::int64_t>(Unsigned(1))); return true;
      case kBinInt2: PushInt(static_cast<std::int64_t>(Unsigned(2))); return true;
      case kLong1: PushLong(Unsigned(1)); return true;
      case kLong4: PushLong(Unsigned(4)); return true;
      case kInt: PushTextInt(Line()); return true;
      case kLong: PushInt(TextInteger(Line())); return true;
      case kBinFloat: {
        std::uint64_t bits = 0;
        for (char c : Take(8)) bits = (bits << 8) | static_cast<unsigned char>(c);  // big-endian
        PushFloat(std::bit_cast<double>(bits));
        return true;
      }
      case kFloat: {
        const std::string text(Line());
        char* end = nullptr;
        const double v = std::strtod(text.c_str(), &end);
        if (text.empty() || end != text.c_str() + text.size()) Fail("FLOAT \"" + text + "\" is not a number");
        PushFloat(v);
        return true;
      }
      default: return false;
    }
  }
  void PushInt(std::int64_t value) {
    Value* v = New(Kind::kInt);
    v->integer = value;
    Push(v);
  }
  void PushFloat(double value) {
    Value* v = New(Kind::kFloat);
    v->real = value;
    Push(v);
  }
  void PushTextInt(std::string_view text) {
    if (text == "01" || text == "00") {  // protocol 0 spells True / False as INT
      Value* v = New(Kind::kBool);
      v->boolean = text == "01";
      Push(v);
      return;
    }
    PushInt(TextInteger(text));
  }
  // LONG1 / LONG4: little-endian two's complement of n bytes.
  void PushLong(std::uint64_t n) {
    if (n > 8) Fail("LONG of " + std::to_string(n) + " bytes is wider than 64 bits");
    const std::string_view b = Take(n);
    std::uint64_t v = 0;
    for (std::size_t i = n; i-- > 0;) v = (v << 8) | static_cast<unsigned char>(b[i]);
    if (n > 0 && n < 8 && (static_cast<unsigned char>(b[n - 1]) & 0x80)) v |= ~std::uint64_t{0} << (8 * n);
    PushInt(static_cast<std::int64_t>(v));
  }

  bool Strings() {
    switch (op_) {
      case kBinUnicode: PushText(Kind::kString, Take(Unsigned(4))); return true;
      case kShortBinUnicode: PushText(Kind::kString, Take(Unsigned(1))); return true;
      case kBinUnicode8: PushText(Kind::kString, Take(Unsigned(8))); return true;
      case kUnicode: PushText(Kind::kString, Line()); return true;
      case kBinString: {
        const auto n = static_cast<std::int32_t>(Unsigned(4));
        if (n < 0) Fail("BINSTRING with a negative length");
        PushText(Kind::kBytes, Take(static_cast<std::uint64_t>(n)));
        return true;
      }
      case kShortBinString: PushText(Kind::kBytes, Take(Unsigned(1))); return true;
      case kBinBytes: PushText(Kind::kBytes, Take(Unsigned(4))); return true;
      case kShortBinBytes: PushText(Kind::kBytes, Take(Unsigned(1))); return true;
      case kBinBytes8: case kByteArray8: PushText(Kind::kBytes, Take(Unsigned(8))); return true;
      case kString: PushText(Kind::kBytes, Unquote(Line())); return true;
      default: return false;
    }
  }
  void PushText(Kind kind, std::string_view text) {
    Value* v = New(kind);
    v->text.assign(text);
    Push(v);
  }
  // Protocol-0 STRING: a quoted repr. Only the quotes are removed; torch never
  // writes this opcode, so escapes are kept as written.
  std::string_view Unquote(std::string_view text) {
    if (text.size() < 2 || text.front() != text.back() || (text.front() != '\'' && text.front() != '"'))
      Fail("STRING argument is not quoted");
    return text.substr(1, text.size() - 2);
  }

  bool Containers() {
    switch (op_) {
      case kMark:
        if (marks_.size() >= kMaxMarks) Fail("more than " + std::to_string(kMaxMarks) + " open MARKs");
        marks_.push_back(stack_.size());
        return true;
      case kPop:
        if (!marks_.empty() && stack_.size() == marks_.back()) {
          marks_.pop_back();  // POP of a MARK itself
        } else {
          Pop();
        }
        return true;
      case kPopMark: PopMark(); return true;
      case kDup: Push(Top()); return true;
      case kEmptyTuple: Push(MakeTuple({})); return true;
      case kTuple: Push(MakeTuple(PopMark())); return true;
      case kTuple1: case kTuple2: case kTuple3: {
        std::vector<Value*> items(op_ - kTuple1 + 1);
        for (std::size_t i = items.size(); i-- > 0;) items[i] = Pop();
        Push(MakeTuple(std::move(items)));
        return true;
      }
      case kEmptyList: Push(New(Kind::kList)); return true;
      case kList: {
        Value* list = New(Kind::kList);
        for (Value* v : PopMark()) list->items.push_back(v);
        Push(list);
        return true;
      }
      case kAppend: { Value* v = Pop(); Append(Top(), {v}); return true; }
      case kAppends: { std::vector<Value*> items = PopMark(); Append(Top(), items); return true; }
      case kEmptyDict: Push(New(Kind::kDict)); return true;
      case kDict: { Value* d = New(Kind::kDict); SetItems(d, PopMark()); Push(d); return true; }
      case kSetItem: { Value* value = Pop(); Value* key = Pop(); SetItems(Top(), {key, value}); return true; }
      case kSetItems: { std::vector<Value*> kv = PopMark(); SetItems(Top(), kv); return true; }
      case kEmptySet: Push(New(Kind::kSet)); return true;
      case kAddItems: {
        std::vector<Value*> items = PopMark();
        Value* set = Top();
        if (set->kind != Kind::kSet) Fail("ADDITEMS on a " + set->Describe());
        set->items.insert(set->items.end(), items.begin(), items.end());
        return true;
      }
      case kFrozenSet: {
        Value* set = New(Kind::kSet);
        for (Value* v : PopMark()) set->items.push_back(v);
        Push(set);
        return true;
      }
      default: return false;
    }
  }
  void Append(Value* target, const std::vector<Value*>& items) {
    if (target->kind != Kind::kList && target->kind != Kind::kCall)
      Fail("APPEND(S) on a " + target->Describe());
    target->items.insert(target->items.end(), items.begin(), items.end());
  }
  void SetItems(Value* target, const std::vector<Value*>& kv) {
    if (target->kind != Kind::kDict && target->kind != Kind::kCall)
      Fail("SETITEM(S) on a " + target->Describe());
    if (kv.size() % 2 != 0) Fail("SETITEMS with an odd number of items");
    for (std::size_t i = 0; i < kv.size(); i += 2) target->entries.emplace_back(kv[i], kv[i + 1]);
  }

  bool Memo() {
    switch (op_) {
      case kBinPut: Put(Unsigned(1)); return true;
      case kLongBinPut: Put(Unsigned(4)); return true;
      case kPut: Put(static_cast<std::uint64_t>(TextInteger(Line()))); return true;
      case kMemoize: Put(memo_.size()); return true;
      case kBinGet: Get(Unsigned(1)); return true;
      case kLongBinGet: Get(Unsigned(4)); return true;
      case kGet: Get(static_cast<std::uint64_t>(TextInteger(Line()))); return true;
      default: return false;
    }
  }
  void Put(std::uint64_t index) {
    if (memo_.size() >= kMaxMemoEntries && !memo_.contains(index))
      Fail("memo holds more than " + std::to_string(kMaxMemoEntries) + " entries");
    memo_[index] = Top();
  }
  void Get(std::uint64_t index) {
    const auto it = memo_.find(index);
    if (it == memo_.end()) Fail("memo key " + std::to_string(index) + " was never stored (opcode " + Hex(op_) + ")");
    Push(it->second);
  }

  bool Objects() {
    switch (op_) {
      case kGlobal: {
        const std::string_view module = Line();
        PushGlobal(module, Line());
        return true;
      }
      case kStackGlobal: {
        Value* name = Pop();
        Value* module = Pop();
        if (module->kind != Kind::kString || name->kind != Kind::kString) Fail("STACK_GLOBAL needs two strings");
        PushGlobal(module->text, name->text);
        return true;
      }
      case kReduce: { Value* args = Pop(); Value* callable = Pop(); Push(Call(callable, args)); return true; }
      case kNewObj: { Value* args = Pop(); Value* cls = Pop(); Push(Call(cls, args)); return true; }
      case kNewObjEx: { Pop(); Value* args = Pop(); Value* cls = Pop(); Push(Call(cls, args)); return true; }
      case kObj: {
        std::vector<Value*> items = PopMark();
        if (items.empty()) Fail("OBJ without a class");
        Value* cls = items.front();
        items.erase(items.begin());
        Push(Call(cls, MakeTuple(std::move(items))));
        return true;
      }
      case kInst: {
        const std::string_view module = Line();
        const std::string_view name = Line();
        Value* args = MakeTuple(PopMark());
        PushGlobal(module, name);
        Push(Call(Pop(), args));
        return true;
      }
      case kBuild: {
        Value* state = Pop();
        Value* target = Top();
        if (target->kind != Kind::kCall && target->kind != Kind::kDict) Fail("BUILD on a " + target->Describe());
        target->state = state;
        return true;
      }
      case kBinPersId: { Value* pid = New(Kind::kPersistentId); pid->args = Pop(); Push(pid); return true; }
      case kPersId: {
        Value* id = New(Kind::kString);
        id->text.assign(Line());
        Value* pid = New(Kind::kPersistentId);
        pid->args = id;
        Push(pid);
        return true;
      }
      default: return false;
    }
  }
  void PushGlobal(std::string_view module, std::string_view name) {
    Value* g = New(Kind::kGlobal);
    g->module.assign(module);
    g->name.assign(name);
    Push(g);
  }
  // collections.OrderedDict() becomes a plain dict so that SETITEMS fill it
  // (torch.save's state dicts); every other call stays a record.
  Value* Call(Value* callable, Value* args) {
    if (args->kind != Kind::kTuple) Fail("call arguments are a " + args->Describe() + ", not a tuple");
    if (callable->IsGlobal("collections", "OrderedDict") && args->items.empty()) return New(Kind::kDict);
    Value* call = New(Kind::kCall);
    call->callable = callable;
    call->args = args;
    return call;
  }

  bool Framing() {
    switch (op_) {
      case kProto: {
        const std::uint64_t version = Unsigned(1);
        if (version > 5) Fail("protocol " + std::to_string(version) + " is newer than 5");
        return true;
      }
      case kFrame: Unsigned(8); return true;  // a read-ahead hint; the opcodes follow inline
      default: return false;
    }
  }

  std::string_view bytes_;
  const std::string& file_;
  const std::string& field_;
  std::size_t pos_ = 0;
  std::size_t op_offset_ = 0;
  unsigned op_ = 0;
  Document doc_;
  std::vector<Value*> stack_;
  std::vector<std::size_t> marks_;
  std::unordered_map<std::uint64_t, Value*> memo_;
};

bool Value::IsGlobal(std::string_view module_name, std::string_view global_name) const {
  return kind == Kind::kGlobal && module == module_name && name == global_name;
}

std::string Value::QualifiedName() const {
  if (kind == Kind::kGlobal) return module + "." + name;
  if (kind == Kind::kCall && callable != nullptr && callable->kind == Kind::kGlobal) return callable->QualifiedName();
  return {};
}

const Value* Value::Get(std::string_view key) const {
  const Value* dict = this;
  if (kind == Kind::kCall) dict = state;
  if (dict == nullptr || dict->kind != Kind::kDict) return nullptr;
  for (auto it = dict->entries.rbegin(); it != dict->entries.rend(); ++it) {  // the last assignment wins
    if (it->first->kind == Kind::kString && it->first->text == key) return it->second;
  }
  return nullptr;
}

std::string Value::Describe() const {
  switch (kind) {
    case Kind::kInt: return "int " + std::to_string(integer);
    case Kind::kBool: return boolean ? "True" : "False";
    case Kind::kString: return "str '" + text.substr(0, 40) + "'";
    case Kind::kTuple: case Kind::kList: case Kind::kSet:
      return std::string(KindName(kind)) + " of " + std::to_string(items.size());
    case Kind::kGlobal: return "global " + QualifiedName();
    case Kind::kCall: {
      const std::string name = QualifiedName();
      return name.empty() ? "object" : name + "(...)";
    }
    default: return KindName(kind);
  }
}

Document Parse(std::string_view bytes, const std::string& file, const std::string& field) {
  return Machine(bytes, file, field).Run();
}

}  // namespace ugs::pickle
