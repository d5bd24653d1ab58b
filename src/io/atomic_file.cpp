// Atomic replacement of a file: write a temporary beside it, fsync, rename(),
// fsync the folder. rename() within one folder (one filesystem) is atomic, so a
// reader sees either the old file or the complete new one, never a mixture.
#include "io/atomic_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <utility>
#include <vector>

#include "util/error.h"

namespace penumbra {
namespace {

[[noreturn]] void fail(const std::string& path, const std::string& what, int err) {
  throw RunError(path + ": " + what + ": " + std::strerror(err));
}

/// The process umask, read without changing it (umask(2) can only be read by
/// setting it, which would race with other threads creating files).
mode_t current_umask() {
  std::ifstream status("/proc/self/status");
  std::string key;
  while (status >> key) {
    if (key == "Umask:") {
      std::string octal;
      status >> octal;
      return mode_t(std::strtoul(octal.c_str(), nullptr, 8) & 0777);
    }
  }
  return 022;
}

// Temporaries alive right now, for the SIGINT / SIGTERM handler: fixed slots
// of plain characters, because a signal handler may call only
// async-signal-safe functions (unlink, signal, raise) and must not allocate.
constexpr int kTempSlots = 64;
constexpr std::size_t kTempPathMax = 4096;
char g_temp_paths[kTempSlots][kTempPathMax];
std::atomic<bool> g_temp_used[kTempSlots];

extern "C" void remove_temporaries_and_die(int sig) {
  for (int i = 0; i < kTempSlots; ++i)
    if (g_temp_used[i].load()) ::unlink(g_temp_paths[i]);
  std::signal(sig, SIG_DFL);
  std::raise(sig);
}

void install_signal_cleanup() {
  static const bool installed = [] {
    for (int sig : {SIGINT, SIGTERM, SIGHUP}) {
      struct sigaction action {};
      action.sa_handler = remove_temporaries_and_die;
      sigemptyset(&action.sa_mask);
      ::sigaction(sig, &action, nullptr);
    }
    return true;
  }();
  (void)installed;
}

/// A slot for `path` in the registry (-1 when all are taken or the path is
/// too long: the file is then only removed by the destructor).
int register_temp(const std::string& path) {
  install_signal_cleanup();
  if (path.size() >= kTempPathMax) return -1;
  for (int i = 0; i < kTempSlots; ++i) {
    bool expected = false;
    if (!g_temp_used[i].load() && g_temp_used[i].compare_exchange_strong(expected, true)) {
      g_temp_used[i].store(false);  // hidden from the handler while the path is copied
      std::memcpy(g_temp_paths[i], path.c_str(), path.size() + 1);
      g_temp_used[i].store(true);
      return i;
    }
  }
  return -1;
}

void unregister_temp(int slot) {
  if (slot >= 0) g_temp_used[slot].store(false);
}

/// Removes the temporary file when it goes out of scope, unless released;
/// a signal removes it too.
class TempFile {
 public:
  explicit TempFile(std::string path) : path_(std::move(path)), slot_(register_temp(path_)) {}
  TempFile(const TempFile&) = delete;
  TempFile& operator=(const TempFile&) = delete;
  ~TempFile() {
    if (!path_.empty()) ::unlink(path_.c_str());
    unregister_temp(slot_);
  }
  const std::string& path() const { return path_; }
  void release() { unregister_temp(hand_over()); }
  /// Gives up the file and its signal slot to a new owner; returns the slot.
  int hand_over() {
    path_.clear();
    return std::exchange(slot_, -1);
  }

 private:
  std::string path_;
  int slot_;
};

OutputGroup* g_open_group = nullptr;

std::filesystem::path folder_of(const std::filesystem::path& target) {
  const auto parent = target.parent_path();
  return parent.empty() ? std::filesystem::path(".") : parent;
}

/// Creates ".NAME.tmpXXXXXX" beside the target, with the permissions an
/// ordinary new file would get (mkstemp makes it 0600).
std::string create_temp(const std::string& path) {
  const std::filesystem::path target(path);
  const std::string name = target.filename().string();
  if (name.empty() || name == "." || name == "..") fail(path, "not a file name", EISDIR);
  const std::string pattern = (folder_of(target) / ("." + name + ".tmpXXXXXX")).string();
  std::vector<char> buf(pattern.begin(), pattern.end());
  buf.push_back('\0');
  const int fd = ::mkstemp(buf.data());
  if (fd < 0) fail(path, "cannot create a temporary file in " + folder_of(target).string(), errno);
  const std::string tmp(buf.data());
  const bool mode_ok = ::fchmod(fd, 0666 & ~current_umask()) == 0;
  const int mode_err = errno;
  ::close(fd);
  if (!mode_ok) {
    ::unlink(tmp.c_str());
    fail(path, "cannot set the permissions of " + tmp, mode_err);
  }
  return tmp;
}

/// Flushes the file's data to disk. A delayed write error (ENOSPC, EIO) that
/// the writer's library did not report surfaces here.
void fsync_file(const std::string& path, const std::string& tmp) {
  const int fd = ::open(tmp.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) fail(path, "the writer did not produce " + tmp, errno);
  if (::fsync(fd) != 0) {
    const int err = errno;
    ::close(fd);
    fail(path, "fsync of " + tmp + " failed", err);
  }
  if (::close(fd) != 0) fail(path, "closing " + tmp + " failed", errno);
}

/// Makes the rename durable. Filesystems that cannot fsync a folder answer
/// EINVAL; that is not an error of ours.
void fsync_folder(const std::string& path) {
  const std::string folder = folder_of(std::filesystem::path(path)).string();
  const int fd = ::open(folder.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) fail(path, "cannot open folder " + folder + " to fsync it", errno);
  const int rc = ::fsync(fd);
  const int err = errno;
  ::close(fd);
  if (rc != 0 && err != EINVAL) fail(path, "fsync of folder " + folder + " failed", err);
}

void write_all(const std::string& path, int fd, std::string_view bytes) {
  while (!bytes.empty()) {
    const ssize_t n = ::write(fd, bytes.data(), bytes.size());
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) fail(path, "write failed", n < 0 ? errno : EIO);
    bytes.remove_prefix(std::size_t(n));
  }
}

}  // namespace

void write_atomically(const std::string& path, const std::function<void(const std::string&)>& write) {
  TempFile tmp(create_temp(path));
  try {
    write(tmp.path());
  } catch (const std::exception& e) {
    const std::string what = e.what();
    if (what.starts_with(path + ": ")) throw RunError(what);  // already names the file
    throw RunError(path + ": writing failed: " + what);
  } catch (...) {
    throw RunError(path + ": writing failed: unknown exception");
  }
  fsync_file(path, tmp.path());
  if (g_open_group) {  // the group renames it at commit, or removes it
    const std::string staged = tmp.path();
    g_open_group->staged_.push_back({staged, path, tmp.hand_over()});
    return;
  }
  if (::rename(tmp.path().c_str(), path.c_str()) != 0)
    fail(path, "rename from " + tmp.path() + " failed", errno);
  tmp.release();
  // From here on the new file is in place; a failure only means it may not
  // survive a power loss.
  fsync_folder(path);
}

OutputGroup::OutputGroup() {
  if (g_open_group) throw RunError("internal: an output group is already open");
  g_open_group = this;
}

OutputGroup::~OutputGroup() {
  for (const Staged& s : staged_) {
    ::unlink(s.temporary.c_str());
    unregister_temp(s.signal_slot);
  }
  if (g_open_group == this) g_open_group = nullptr;
}

void OutputGroup::commit() {
  g_open_group = nullptr;
  std::size_t done = 0;
  for (; done < staged_.size(); ++done) {
    const Staged s = staged_[done];
    if (::rename(s.temporary.c_str(), s.target.c_str()) != 0) {
      const int err = errno;
      staged_.erase(staged_.begin(), staged_.begin() + std::ptrdiff_t(done));  // the rest: removed by the destructor
      fail(s.target, "rename from " + s.temporary + " failed", err);
    }
    unregister_temp(s.signal_slot);
  }
  for (const Staged& s : staged_) fsync_folder(s.target);
  staged_.clear();
}

std::string output_problem(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0) {
    if (S_ISDIR(st.st_mode)) return "is a folder";
    if (!S_ISREG(st.st_mode))
      return S_ISCHR(st.st_mode) || S_ISBLK(st.st_mode)
                 ? "is a device, and Penumbra writes regular files only (it never replaces one)"
                 : "is not a regular file, and Penumbra writes regular files only (it never replaces one)";
  }
  const std::string folder = folder_of(std::filesystem::path(path)).string();
  if (::stat(folder.c_str(), &st) != 0 || !S_ISDIR(st.st_mode)) return "its folder " + folder + " does not exist";
  if (::access(folder.c_str(), W_OK) != 0) return "its folder " + folder + " is not writable";
  return {};
}

void write_file_atomically(const std::string& path, std::string_view bytes) {
  write_atomically(path, [&](const std::string& tmp) {
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_TRUNC | O_CLOEXEC);
    if (fd < 0) fail(path, "cannot open " + tmp, errno);
    try {
      write_all(path, fd, bytes);
    } catch (...) {
      ::close(fd);
      throw;
    }
    if (::close(fd) != 0) fail(path, "closing " + tmp + " failed", errno);
  });
}

}  // namespace penumbra
