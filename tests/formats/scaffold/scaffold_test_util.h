// Helpers for the Scaffold-GS checkpoint tests: the committed fixtures
// (tools/make_scaffold_fixtures.py), temp copies to mutate, zip surgery with
// libzip, a tiny pickle writer for hand-built archives, and an assertion on
// FormatError's file, field and message.
#pragma once

#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "ugs/formats/error.h"

namespace ugs::scaffold_test {

// tests/fixtures/scaffold_gs/<relative>.
std::string FixturePath(const std::string& relative);

// A fresh directory under the system temp dir, removed on destruction.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  std::string Path(const std::string& relative = "") const { return (dir_ / relative).string(); }

 private:
  std::filesystem::path dir_;
};

// A temp copy of one fixture case folder ("default", "full", "unite").
class CaseCopy {
 public:
  explicit CaseCopy(const std::string& case_name);
  std::string Path(const std::string& relative = "") const { return dir_.Path("case/" + relative); }

 private:
  TempDir dir_;
};

std::string ReadFile(const std::string& path);
void WriteFile(const std::string& path, std::string_view bytes);
// Replaces the first occurrence of from by to; fails the test when absent.
void ReplaceInFile(const std::string& path, const std::string& from, const std::string& to);

// Zip surgery. Entries are named by their path after the first folder
// ("data.pkl", "data/3"), as the reader matches them.
std::string ReadZipEntry(const std::string& zip_path, const std::string& suffix);
void ReplaceZipEntry(const std::string& zip_path, const std::string& suffix, std::string_view bytes);
void DeleteZipEntry(const std::string& zip_path, const std::string& suffix);
// A new zip holding these (full name, bytes) entries, stored uncompressed as
// torch writes them, or deflated.
void WriteZip(const std::string& path, const std::vector<std::pair<std::string, std::string>>& entries,
              bool deflate = false);

// A binary little-endian PLY whose only element, vertex, is all float (what
// Scaffold-GS's save_ply writes), for mutation.
struct FloatPly {
  std::vector<std::string> names;
  std::vector<std::vector<float>> rows;

  std::size_t Column(const std::string& name) const;  // fails the test when absent
};
FloatPly ReadFloatPly(const std::string& path);
void WriteFloatPly(const std::string& path, const FloatPly& ply);

// Little-endian float32 bytes.
std::string FloatBytes(const std::vector<float>& values);

// Emits pickle opcodes (protocol 2 subset), for hand-built data.pkl files.
class PickleWriter {
 public:
  PickleWriter& Proto(int version);
  PickleWriter& Op(unsigned char opcode);
  PickleWriter& Raw(std::string_view bytes);
  PickleWriter& Global(const std::string& module, const std::string& name);  // GLOBAL
  PickleWriter& Str(const std::string& s);                                   // BINUNICODE
  PickleWriter& Int(std::int64_t v);       // BININT1 / BININT2 / BININT / LONG1, the smallest that fits
  PickleWriter& Put(int memo);             // BINPUT
  PickleWriter& GetMemo(int memo);         // BINGET
  // _rebuild_tensor_v2(('storage', torch.<storage_type>, key, 'cpu', numel), offset, sizes, strides,
  // False, OrderedDict())
  PickleWriter& Tensor(const std::string& key, std::int64_t numel, std::int64_t offset,
                       const std::vector<std::int64_t>& sizes, const std::vector<std::int64_t>& strides,
                       const std::string& storage_type = "FloatStorage", const std::string& location = "cpu");
  PickleWriter& IntTuple(const std::vector<std::int64_t>& values);
  std::string Stop();  // appends STOP and returns the bytes

 private:
  std::string bytes_;
};

// Asserts that fn throws FormatError whose file() is file, field() is field
// and whose what() contains every part.
template <typename Fn>
::testing::AssertionResult FailsWith(Fn&& fn, const std::string& file, const std::string& field,
                                     const std::vector<std::string_view>& parts = {}) {
  try {
    fn();
  } catch (const FormatError& error) {
    const std::string what = error.what();
    if (error.file() != file) return ::testing::AssertionFailure() << "names file " << error.file() << ": " << what;
    if (error.field() != field)
      return ::testing::AssertionFailure() << "names field " << error.field() << ", not " << field << ": " << what;
    if (what.find('\n') != std::string::npos) return ::testing::AssertionFailure() << "not one line: " << what;
    for (std::string_view part : parts)
      if (what.find(part) == std::string::npos)
        return ::testing::AssertionFailure() << "\"" << what << "\" does not contain \"" << part << "\"";
    return ::testing::AssertionSuccess() << what;
  } catch (const std::exception& error) {
    return ::testing::AssertionFailure() << "threw a non-FormatError: " << error.what();
  }
  return ::testing::AssertionFailure() << "did not throw";
}

}  // namespace ugs::scaffold_test
