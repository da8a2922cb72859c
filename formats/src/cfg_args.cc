#include "cfg_args.h"

#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>

#include "ugs/formats/error.h"

namespace ugs::cfg_args {
namespace {

using Kind = Literal::Kind;

// Deeper nesting than this is not an argparse Namespace; the limit keeps the
// recursive parser's stack bounded.
constexpr int kMaxDepth = 64;

bool IsIdentStart(char c) { return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '_'; }
bool IsIdentChar(char c) { return IsIdentStart(c) || (c >= '0' && c <= '9'); }
bool IsDigit(char c) { return c >= '0' && c <= '9'; }

void AppendUtf8(std::uint32_t cp, std::string* out) {
  if (cp < 0x80) {
    out->push_back(static_cast<char>(cp));
  } else if (cp < 0x800) {
    out->push_back(static_cast<char>(0xC0 | (cp >> 6)));
    out->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
  } else if (cp < 0x10000) {
    out->push_back(static_cast<char>(0xE0 | (cp >> 12)));
    out->push_back(static_cast<char>(0x80 | ((cp >> 6) & 0x3F)));
    out->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
  } else {
    out->push_back(static_cast<char>(0xF0 | (cp >> 18)));
    out->push_back(static_cast<char>(0x80 | ((cp >> 12) & 0x3F)));
    out->push_back(static_cast<char>(0x80 | ((cp >> 6) & 0x3F)));
    out->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
  }
}

Literal Make(Kind kind) {
  Literal out;
  out.kind = kind;
  return out;
}

Literal MakeText(Kind kind, std::string text) {
  Literal out = Make(kind);
  out.text = std::move(text);
  return out;
}

class Parser {
 public:
  Parser(std::string_view text, const std::string& file) : s_(text), file_(file) {}

  std::vector<std::pair<std::string, Literal>> Namespace() {
    Skip();
    if (Identifier() != "Namespace") Fail("expected Namespace(");
    Expect('(');
    std::vector<std::pair<std::string, Literal>> args;
    std::set<std::string> seen;
    auto add = [&](std::string key, Literal value) {
      if (!seen.insert(key).second) throw FormatError(file_, key, "appears twice in the Namespace");
      args.emplace_back(std::move(key), std::move(value));
    };
    while (!Accept(')')) {
      if (Accept('*')) {  // Python >= 3.9 writes non-identifier keys as **{'a-b': 1}
        Expect('*');
        const Literal dict = Value(1);
        if (dict.kind != Kind::kDict) Fail("expected a dict after **");
        for (std::size_t i = 0; i + 1 < dict.items.size(); i += 2)
          if (dict.items[i].kind == Kind::kString) add(dict.items[i].text, dict.items[i + 1]);
      } else {
        std::string key(Identifier());
        if (key.empty()) Fail("expected an argument name");
        Expect('=');
        add(std::move(key), Value(1));
      }
      if (!Accept(',')) {
        Expect(')');
        break;
      }
    }
    Skip();
    if (pos_ != s_.size()) Fail("unexpected text after Namespace(...)");
    return args;
  }

 private:
  [[noreturn]] void Fail(const std::string& what) const {
    throw FormatError(file_, "text", "not a Namespace(...) repr: " + what + " at character " + std::to_string(pos_));
  }
  void Skip() {
    while (pos_ < s_.size() && (s_[pos_] == ' ' || s_[pos_] == '\n' || s_[pos_] == '\t' || s_[pos_] == '\r')) ++pos_;
  }
  char Peek() {
    Skip();
    return pos_ < s_.size() ? s_[pos_] : '\0';
  }
  bool Accept(char c) {
    if (Peek() != c) return false;
    ++pos_;
    return true;
  }
  void Expect(char c) {
    if (!Accept(c)) Fail(std::string("expected '") + c + "'");
  }
  std::string_view Identifier() {
    Skip();
    const std::size_t start = pos_;
    if (pos_ < s_.size() && IsIdentStart(s_[pos_])) {
      while (pos_ < s_.size() && (IsIdentChar(s_[pos_]) || s_[pos_] == '.')) ++pos_;
    }
    return s_.substr(start, pos_ - start);
  }

  Literal Value(int depth) {
    if (depth > kMaxDepth) Fail("nesting deeper than " + std::to_string(kMaxDepth));
    const char c = Peek();
    if (c == '\'' || c == '"') return String();
    if (IsDigit(c) || c == '-' || c == '+' || c == '.') return Number();
    if (c == '[') return Sequence(Kind::kList, ']', depth);
    if (c == '(') return Parenthesised(depth);
    if (c == '{') return Braces(depth);
    if (c == '<') return Opaque();
    if (IsIdentStart(c)) return Name(depth);
    Fail(c == '\0' ? "unexpected end" : std::string("unexpected '") + c + "'");
  }

  Literal String() {
    const char quote = s_[pos_++];
    Literal out;
    out.kind = Kind::kString;
    while (true) {
      if (pos_ >= s_.size()) Fail("unterminated string");
      const char c = s_[pos_++];
      if (c == quote) return out;
      if (c != '\\') {
        out.text.push_back(c);
        continue;
      }
      if (pos_ >= s_.size()) Fail("unterminated string");
      Escape(s_[pos_++], &out.text);
    }
  }
  void Escape(char e, std::string* out) {
    switch (e) {
      case 'n': out->push_back('\n'); return;
      case 't': out->push_back('\t'); return;
      case 'r': out->push_back('\r'); return;
      case 'a': out->push_back('\a'); return;
      case 'b': out->push_back('\b'); return;
      case 'f': out->push_back('\f'); return;
      case 'v': out->push_back('\v'); return;
      case '\\': case '\'': case '"': out->push_back(e); return;
      case '\n': return;  // line continuation
      case 'x': AppendUtf8(HexDigits(2), out); return;
      case 'u': AppendUtf8(HexDigits(4), out); return;
      case 'U': AppendUtf8(HexDigits(8), out); return;
      default:
        if (e >= '0' && e <= '7') {  // octal, up to three digits
          std::uint32_t v = e - '0';
          for (int i = 0; i < 2 && pos_ < s_.size() && s_[pos_] >= '0' && s_[pos_] <= '7'; ++i) v = v * 8 + (s_[pos_++] - '0');
          AppendUtf8(v, out);
          return;
        }
        out->push_back('\\');  // Python keeps unknown escapes as written
        out->push_back(e);
    }
  }
  std::uint32_t HexDigits(int n) {
    if (s_.size() - pos_ < static_cast<std::size_t>(n)) Fail("truncated \\x/\\u escape");
    std::uint32_t v = 0;
    const auto [end, ec] = std::from_chars(s_.data() + pos_, s_.data() + pos_ + n, v, 16);
    if (ec != std::errc() || end != s_.data() + pos_ + n || v > 0x10FFFF) Fail("bad \\x/\\u escape");
    pos_ += n;
    return v;
  }

  Literal Number() {
    const std::size_t start = pos_;
    if (s_[pos_] == '-' || s_[pos_] == '+') ++pos_;
    if (s_.substr(pos_, 3) == "inf" || s_.substr(pos_, 3) == "nan") {
      Literal out;
      out.kind = Kind::kFloat;
      out.real = s_[pos_] == 'i' ? std::numeric_limits<double>::infinity() : std::numeric_limits<double>::quiet_NaN();
      if (s_[start] == '-') out.real = -out.real;
      pos_ += 3;
      return out;
    }
    bool is_float = false;
    while (pos_ < s_.size()) {
      const char c = s_[pos_];
      if (c == '.' || c == 'e' || c == 'E') {
        is_float = true;
      } else if ((c == '-' || c == '+') && (s_[pos_ - 1] == 'e' || s_[pos_ - 1] == 'E')) {
      } else if (!IsDigit(c) && c != '_') {
        break;
      }
      ++pos_;
    }
    std::string token;
    for (char c : s_.substr(start, pos_ - start))
      if (c != '_' && !(c == '+' && token.empty())) token.push_back(c);
    return NumberFromToken(token, is_float);
  }
  Literal NumberFromToken(const std::string& token, bool is_float) {
    Literal out;
    const char* first = token.data();
    const char* last = token.data() + token.size();
    if (is_float) {
      out.kind = Kind::kFloat;
      const auto [end, ec] = std::from_chars(first, last, out.real);
      if (ec != std::errc() || end != last) Fail("bad number \"" + token + "\"");
      return out;
    }
    out.kind = Kind::kInt;
    const auto [end, ec] = std::from_chars(first, last, out.integer);
    if (ec == std::errc::result_out_of_range) {
      out.kind = Kind::kBigInt;  // Python ints are unbounded; only ours must fit
      out.text = token;
    } else if (ec != std::errc() || end != last) {
      Fail("bad number \"" + token + "\"");
    }
    return out;
  }

  // [a, b] / (a, b) / {a, b}, with an optional trailing comma.
  Literal Sequence(Kind kind, char close, int depth) {
    ++pos_;
    Literal out;
    out.kind = kind;
    while (!Accept(close)) {
      out.items.push_back(Value(depth + 1));
      if (!Accept(',')) {
        Expect(close);
        break;
      }
    }
    return out;
  }
  // () and (a,) are tuples; (a) is a.
  Literal Parenthesised(int depth) {
    const std::size_t start = pos_;
    ++pos_;
    if (Accept(')')) return Make(Kind::kTuple);
    Literal first = Value(depth + 1);
    if (Accept(')')) return first;
    pos_ = start;
    return Sequence(Kind::kTuple, ')', depth);
  }
  Literal Braces(int depth) {
    const std::size_t start = pos_;
    ++pos_;
    if (Accept('}')) return Make(Kind::kDict);
    Value(depth + 1);
    const bool is_dict = Accept(':');
    pos_ = start;
    if (!is_dict) return Sequence(Kind::kSet, '}', depth);
    ++pos_;
    Literal out;
    out.kind = Kind::kDict;
    while (!Accept('}')) {
      out.items.push_back(Value(depth + 1));
      Expect(':');
      out.items.push_back(Value(depth + 1));
      if (!Accept(',')) {
        Expect('}');
        break;
      }
    }
    return out;
  }
  // <function f at 0x7f...>: the default repr of an object, kept as text.
  Literal Opaque() {
    const std::size_t start = pos_;
    int open = 0;
    do {
      if (pos_ >= s_.size()) Fail("unterminated <...>");
      if (s_[pos_] == '<') ++open;
      if (s_[pos_] == '>') --open;
      ++pos_;
    } while (open > 0);
    return MakeText(Kind::kOpaque, std::string(s_.substr(start, pos_ - start)));
  }
  // True, False, None, inf, nan, a string prefix (b'..', r'..'), or a call
  // such as PosixPath('/x') whose arguments are parsed and kept.
  Literal Name(int depth) {
    const std::size_t start = pos_;
    const std::string_view name = Identifier();
    if (name == "True" || name == "False") {
      Literal out = Make(Kind::kBool);
      out.boolean = name == "True";
      return out;
    }
    if (name == "None") return Literal{};
    if (name == "inf" || name == "nan") {
      pos_ = start;
      return Number();
    }
    if (name.size() <= 2 && pos_ < s_.size() && (s_[pos_] == '\'' || s_[pos_] == '"')) return String();
    if (Peek() != '(') return MakeText(Kind::kOpaque, std::string(name));
    Literal call = Sequence(Kind::kCall, ')', depth);
    call.text = std::string(s_.substr(start, pos_ - start));
    return call;
  }

  std::string_view s_;
  const std::string& file_;
  std::size_t pos_ = 0;
};

const Literal& Require(const std::vector<std::pair<std::string, Literal>>& args, const std::string& key,
                       const std::string& file) {
  for (const auto& [name, value] : args)
    if (name == key) return value;
  throw FormatError(file, key,
                    "missing (Scaffold-GS's train.py writes it; a cfg_args from a version before appearance_dim and "
                    "add_*_dist is not supported)");
}

std::string ValueText(const Literal& v) {
  switch (v.kind) {
    case Kind::kNone: return "None";
    case Kind::kBool: return v.boolean ? "True" : "False";
    case Kind::kInt: return std::to_string(v.integer);
    case Kind::kFloat: {
      std::ostringstream out;
      out << v.real;
      return out.str();
    }
    case Kind::kString: return "'" + v.text.substr(0, 40) + "'";
    default: return v.text.empty() ? v.TypeName() : v.text.substr(0, 40);
  }
}

int RequireInt(const std::vector<std::pair<std::string, Literal>>& args, const std::string& key, int lo, int hi,
               const std::string& file) {
  const Literal& v = Require(args, key, file);
  if (v.kind != Kind::kInt)
    throw FormatError(file, key, "is " + ValueText(v) + " (" + v.TypeName() + "), expected an integer");
  if (v.integer < lo || v.integer > hi)
    throw FormatError(file, key, "is " + std::to_string(v.integer) + ", expected " + std::to_string(lo) + ".." +
                                     std::to_string(hi));
  return static_cast<int>(v.integer);
}

bool RequireBool(const std::vector<std::pair<std::string, Literal>>& args, const std::string& key,
                 const std::string& file) {
  const Literal& v = Require(args, key, file);
  if (v.kind != Kind::kBool)
    throw FormatError(file, key, "is " + ValueText(v) + " (" + v.TypeName() + "), expected True or False");
  return v.boolean;
}

double RequireNumber(const std::vector<std::pair<std::string, Literal>>& args, const std::string& key,
                     const std::string& file) {
  const Literal& v = Require(args, key, file);
  if (v.kind == Kind::kInt) return static_cast<double>(v.integer);
  if (v.kind != Kind::kFloat || !std::isfinite(v.real))
    throw FormatError(file, key, "is " + ValueText(v) + " (" + v.TypeName() + "), expected a finite number");
  return v.real;
}

}  // namespace

std::string Literal::TypeName() const {
  switch (kind) {
    case Kind::kNone: return "None";
    case Kind::kBool: return "a bool";
    case Kind::kInt: return "an integer";
    case Kind::kBigInt: return "an integer beyond 64 bits";
    case Kind::kFloat: return "a float";
    case Kind::kString: return "a string";
    case Kind::kList: return "a list";
    case Kind::kTuple: return "a tuple";
    case Kind::kDict: return "a dict";
    case Kind::kSet: return "a set";
    case Kind::kCall: return "a call";
    case Kind::kOpaque: return "an object";
  }
  return "?";
}

std::vector<std::pair<std::string, Literal>> ParseNamespace(std::string_view text, const std::string& file) {
  return Parser(text, file).Namespace();
}

ScaffoldGsConfig ConfigFromNamespace(const std::vector<std::pair<std::string, Literal>>& args,
                                     const std::string& file) {
  // The caps of scaffold_gs.h: far above any real model (32, 10, 32), they
  // keep every product of them (7 * n_offsets * feat_dim, ...) inside int.
  ScaffoldGsConfig c;
  c.feat_dim = RequireInt(args, "feat_dim", 1, kMaxScaffoldFeatDim, file);
  c.n_offsets = RequireInt(args, "n_offsets", 1, kMaxScaffoldOffsets, file);
  c.voxel_size = RequireNumber(args, "voxel_size", file);
  c.appearance_dim = RequireInt(args, "appearance_dim", 0, kMaxScaffoldAppearanceDim, file);
  c.use_feat_bank = RequireBool(args, "use_feat_bank", file);
  c.add_opacity_dist = RequireBool(args, "add_opacity_dist", file);
  c.add_cov_dist = RequireBool(args, "add_cov_dist", file);
  c.add_color_dist = RequireBool(args, "add_color_dist", file);
  if (c.use_feat_bank && c.feat_dim % 4 != 0)
    throw FormatError(file, "feat_dim",
                      "is " + std::to_string(c.feat_dim) + ", not a multiple of 4 as use_feat_bank requires");
  return c;
}

ScaffoldGsConfig ReadCfgArgs(const std::string& path) {
  std::error_code error;
  if (!std::filesystem::is_regular_file(path, error))
    throw FormatError(path, "file", "missing (Scaffold-GS's train.py writes it next to point_cloud/)");
  if (std::filesystem::file_size(path, error) > (std::uintmax_t{1} << 20))
    throw FormatError(path, "file", "larger than 1 MiB: not a cfg_args");
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  if (!in) throw FormatError(path, "file", "cannot be read");
  return ConfigFromNamespace(ParseNamespace(text.str(), path), path);
}

}  // namespace ugs::cfg_args
