// Typed errors. Library code throws; only the CLI turns them into exit codes.
#pragma once

#include <stdexcept>
#include <string>

namespace penumbra {

/// Bad user input: names the file and, where it applies, the line.
/// what() is "FILE:LINE: message" or "FILE: message", on one line: control
/// characters in either (a library's message may quote the file's bytes, a
/// channel name with a newline, say) are written as \xNN.
class InputError : public std::runtime_error {
 public:
  InputError(std::string file, int line, const std::string& message)
      : std::runtime_error(format(file, line, message)),
        file_(std::move(file)), line_(line), message_(one_line(message)) {}
  const std::string& file() const { return file_; }
  int line() const { return line_; }  // 0 when no line applies
  const std::string& message() const { return message_; }

 private:
  static std::string one_line(const std::string& text) {
    static const char* const kHex = "0123456789abcdef";
    std::string out;
    for (const char ch : text) {
      const auto c = static_cast<unsigned char>(ch);
      if (c >= 0x20 && c != 0x7f) {
        out += ch;
        continue;
      }
      out += "\\x";
      out += kHex[c >> 4];
      out += kHex[c & 15];
    }
    return out;
  }
  static std::string format(const std::string& file, int line, const std::string& m) {
    const std::string f = one_line(file);
    return line > 0 ? f + ":" + std::to_string(line) + ": " + one_line(m) : f + ": " + one_line(m);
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
