#include "util/text_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include <fmt/format.h>

namespace penumbra {
namespace {

std::string open_problem(int err) {
  if (err == ENOENT || err == ENOTDIR) return "no such file";
  if (err == EACCES) return "permission denied";
  return std::strerror(err);
}

std::string size_words(double bytes) {
  return bytes >= 1e9 ? fmt::format("{:.3g} GB", bytes / 1e9) : fmt::format("{:.3g} MB", bytes / 1e6);
}

/// The kind of file `st` describes, when it is not one an input may be.
std::string kind_problem(const struct stat& st, std::uint64_t max_bytes) {
  if (S_ISDIR(st.st_mode)) return "is a folder, not a file";
  if (S_ISFIFO(st.st_mode)) return "is a FIFO (named pipe), not a regular file";
  if (S_ISCHR(st.st_mode) || S_ISBLK(st.st_mode)) return "is a device, not a regular file";
  if (S_ISSOCK(st.st_mode)) return "is a socket, not a regular file";
  if (!S_ISREG(st.st_mode)) return "is not a regular file";
  if (std::uint64_t(st.st_size) > max_bytes)
    return fmt::format("is {}, more than the {} an input may have", size_words(double(st.st_size)),
                       size_words(double(max_bytes)));
  return {};
}

/// Opens `path` for reading without blocking (a FIFO would block an
/// ordinary open until a writer comes) and checks what it is. Returns the
/// descriptor, or -1 with `why` set.
int open_input(const std::string& path, std::uint64_t max_bytes, std::string& why) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    why = open_problem(errno);
    return -1;
  }
  struct stat st {};
  why = ::fstat(fd, &st) != 0 ? std::string(std::strerror(errno)) : kind_problem(st, max_bytes);
  if (!why.empty()) {
    ::close(fd);
    return -1;
  }
  return fd;
}

}  // namespace

std::string input_problem(const std::string& path, std::uint64_t max_bytes) {
  std::string why;
  const int fd = open_input(path, max_bytes, why);
  if (fd >= 0) ::close(fd);
  return why;
}

bool read_text_file(const std::string& path, std::string* text, std::string* why, std::uint64_t max_bytes) {
  std::string problem;
  const int fd = open_input(path, max_bytes, problem);
  text->clear();
  char buf[1 << 16];
  while (fd >= 0 && problem.empty()) {
    const ssize_t n = ::read(fd, buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) problem = std::string("read failed: ") + std::strerror(errno);
    if (n <= 0) break;
    text->append(buf, std::size_t(n));
    if (text->size() > max_bytes) problem = fmt::format("grew past the {} an input may have", size_words(double(max_bytes)));
  }
  if (fd >= 0) ::close(fd);
  if (why) *why = problem;
  return problem.empty();
}

}  // namespace penumbra
