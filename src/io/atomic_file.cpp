// Atomic replacement of a file: write a temporary beside it, fsync, rename(),
// fsync the folder. rename() within one folder (one filesystem) is atomic, so a
// reader sees either the old file or the complete new one, never a mixture.
#include "io/atomic_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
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

/// Removes the temporary file when it goes out of scope, unless released.
class TempFile {
 public:
  explicit TempFile(std::string path) : path_(std::move(path)) {}
  TempFile(const TempFile&) = delete;
  TempFile& operator=(const TempFile&) = delete;
  ~TempFile() {
    if (!path_.empty()) ::unlink(path_.c_str());
  }
  const std::string& path() const { return path_; }
  void release() { path_.clear(); }

 private:
  std::string path_;
};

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
  if (::rename(tmp.path().c_str(), path.c_str()) != 0)
    fail(path, "rename from " + tmp.path() + " failed", errno);
  tmp.release();
  // From here on the new file is in place; a failure only means it may not
  // survive a power loss.
  fsync_folder(path);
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
