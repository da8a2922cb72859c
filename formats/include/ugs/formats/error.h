// Errors raised by every reader and writer: they name the file, the element or
// field, and the offending value, so a user can fix the input without a debugger.
#pragma once

#include <stdexcept>
#include <string>

namespace ugs {

class FormatError : public std::runtime_error {
 public:
  // what() reads "<file>: <field>: <message>".
  FormatError(std::string file, std::string field, const std::string& message)
      : std::runtime_error(file + ": " + field + ": " + message),
        file_(std::move(file)),
        field_(std::move(field)) {}

  const std::string& file() const { return file_; }
  const std::string& field() const { return field_; }

 private:
  std::string file_;
  std::string field_;
};

}  // namespace ugs
