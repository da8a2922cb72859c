// A training run's state beside its model, for --checkpoint-every and
// --resume: named arrays (the Adam moments and step counts, the densification
// statistics, the photo order), the iterations done and the training seconds
// spent. The file is the project's own small binary layout (below); the model
// itself is written as a map file next to it.
//
// File layout (little-endian): "UGSTRAIN", u32 version (1), u32 entries;
// per entry: u8 kind (0 float32, 1 int64, 2 float64), u32 name length, the
// name, u64 count, the values.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace ugs {

struct TrainState {
  std::string model;  // "scaffold" | "3dgs": the trainer that wrote it
  std::map<std::string, std::vector<float>> floats;
  std::map<std::string, std::vector<int64_t>> ints;
  std::map<std::string, std::vector<double>> doubles;

  // Throws std::invalid_argument naming the entry when it is missing or not n long (n < 0: any length).
  const std::vector<float>& Floats(const std::string& name, long long n = -1) const;
  const std::vector<int64_t>& Ints(const std::string& name, long long n = -1) const;
  double Double(const std::string& name) const;
};

// Writes via a temporary file renamed into place. Throws FormatError on failure.
void WriteTrainState(const std::string& path, const TrainState& state);
// Throws FormatError naming the file and what is wrong: not a state file, an
// unknown version, a truncated or oversized entry, an unknown kind, a
// duplicate name.
TrainState ReadTrainState(const std::string& path);

}  // namespace ugs
