// Typed errors. Library code throws; only the CLI turns them into exit codes.
#pragma once

#include <stdexcept>
#include <string>

namespace penumbra {

/// Bad user input: names the file and, where it applies, the line.
/// what() is "FILE:LINE: message" or "FILE: message".
class InputError : public std::runtime_error {
 public:
  InputError(std::string file, int line, const std::string& message)
      : std::runtime_error(format(file, line, message)),
        file_(std::move(file)), line_(line), message_(message) {}
  const std::string& file() const { return file_; }
  int line() const { return line_; }  // 0 when no line applies
  const std::string& message() const { return message_; }

 private:
  static std::string format(const std::string& file, int line, const std::string& m) {
    return line > 0 ? file + ":" + std::to_string(line) + ": " + m : file + ": " + m;
  }
  std::string file_;
  int line_;
  std::string message_;
};

/// A run that failed for a reason other than bad input (I/O, a broken invariant).
class RunError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace penumbra
