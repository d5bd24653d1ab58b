// Outputs are never left half-written: data goes to a temporary file beside
// the target, is flushed and fsync'ed, then renamed over it in one step.
#pragma once

#include <functional>
#include <string>
#include <string_view>
#include <vector>

namespace penumbra {

/// Calls `write(tmp_path)` to produce the file at a temporary path in the same
/// folder, then fsyncs and renames it onto `path`. On any failure (the writer
/// throws, the disk is full, the rename fails) the temporary file is removed,
/// an earlier `path` is left untouched, and RunError names the file.
void write_atomically(const std::string& path, const std::function<void(const std::string&)>& write);

/// Convenience: atomically writes `bytes` to `path`.
void write_file_atomically(const std::string& path, std::string_view bytes);

/// All outputs of one run land together or not at all. While a group is
/// open, write_atomically writes, flushes and fsyncs each file as its
/// temporary and stops there; commit() then renames every one onto its
/// target. A group destroyed uncommitted (a later output failed) removes its
/// temporaries, so no target is created or changed. One group at a time.
class OutputGroup {
 public:
  OutputGroup();
  OutputGroup(const OutputGroup&) = delete;
  OutputGroup& operator=(const OutputGroup&) = delete;
  ~OutputGroup();
  /// Renames the temporaries onto their targets in the order written.
  /// Throws RunError when a rename fails (the rest are removed).
  void commit();

 private:
  friend void write_atomically(const std::string&, const std::function<void(const std::string&)>&);
  struct Staged {
    std::string temporary, target;
    int signal_slot;  // in the registry that SIGINT / SIGTERM clean up
  };
  std::vector<Staged> staged_;
};

/// Why `path` may not be written as an output, in words ("is a folder",
/// "is a device, and Penumbra writes regular files only", "its folder ...
/// does not exist"); empty when it may. Checked before any work is done.
std::string output_problem(const std::string& path);

}  // namespace penumbra
