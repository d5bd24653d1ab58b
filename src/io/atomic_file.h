// Outputs are never left half-written: data goes to a temporary file beside
// the target, is flushed and fsync'ed, then renamed over it in one step.
#pragma once

#include <functional>
#include <string>
#include <string_view>

namespace penumbra {

/// Calls `write(tmp_path)` to produce the file at a temporary path in the same
/// folder, then fsyncs and renames it onto `path`. On any failure (the writer
/// throws, the disk is full, the rename fails) the temporary file is removed,
/// an earlier `path` is left untouched, and RunError names the file.
void write_atomically(const std::string& path, const std::function<void(const std::string&)>& write);

/// Convenience: atomically writes `bytes` to `path`.
void write_file_atomically(const std::string& path, std::string_view bytes);

}  // namespace penumbra
