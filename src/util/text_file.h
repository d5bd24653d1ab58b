// Reading a whole input file, with the reason when it cannot be read.
#pragma once

#include <string>

namespace penumbra {

/// Reads the regular file at `path` into `text`. On failure returns false and
/// leaves errno saying why: ENOENT, EACCES, EISDIR for a folder (which
/// std::ifstream would open and then throw on), an I/O error while reading.
bool read_text_file(const std::string& path, std::string* text);

}  // namespace penumbra
