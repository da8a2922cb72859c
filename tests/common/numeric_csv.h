// Test helper: the rows of a numeric CSV file with a header line (fixtures
// written by other programs: torch's decoded Gaussians, a version 1 map's
// values).
#pragma once

#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace ugs::test {

inline std::vector<std::vector<double>> ReadNumericCsv(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);  // the header
  std::vector<std::vector<double>> rows;
  while (std::getline(in, line)) {
    std::stringstream fields(line);
    std::string field;
    rows.emplace_back();
    while (std::getline(fields, field, ',')) rows.back().push_back(std::stod(field));
  }
  return rows;
}

}  // namespace ugs::test
