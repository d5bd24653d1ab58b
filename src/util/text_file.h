// Reading a whole input file, with the reason in words when it cannot be read.
#pragma once

#include <cstdint>
#include <string>

namespace penumbra {

/// The most bytes an input file may have: 4 GiB (an OBJ of 10^7 polygons is
/// about 1 GB). Larger files are refused before a byte is read.
constexpr std::uint64_t kMaxInputBytes = std::uint64_t(4) << 30;

/// What keeps `path` from being read as an input, in words: "no such file",
/// "is a folder, not a file", "is a FIFO (named pipe), not a regular file",
/// "is a device, not a regular file", "is 5.2 GB, more than the 4 GB an input
/// may have", or the system's reason; empty when it is a regular file within
/// `max_bytes`. Opening never blocks: a FIFO is named, not waited on.
std::string input_problem(const std::string& path, std::uint64_t max_bytes = kMaxInputBytes);

/// Reads the regular file at `path` into `text`. On failure returns false
/// and, when `why` is given, says why as input_problem does (or the read
/// error).
bool read_text_file(const std::string& path, std::string* text, std::string* why = nullptr,
                    std::uint64_t max_bytes = kMaxInputBytes);

}  // namespace penumbra
