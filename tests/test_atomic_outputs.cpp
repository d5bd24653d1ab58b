// Outputs are never half-written, checked on the real
// executable: a run killed (SIGKILL) while it writes leaves the earlier output
// byte-identical, and a full disk is exit status 1 with one line naming the
// file, the earlier output untouched and no temporary file left.
//
// The kill is made deterministic with inotify: the writer's temporary file
// (".NAME.tmpXXXXXX" beside the output, io/atomic_file.cpp) is watched, and
// at its first write the process is stopped, the files are checked while it
// is frozen mid-write, and then it is killed.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/inotify.h>
#include <sys/mount.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <optional>
#include <thread>

#include "support/run.h"

extern char** environ;

namespace penumbra {
namespace {

namespace fs = std::filesystem;
using test::TempDir;

using test::slurp;
using test::spit;

std::vector<std::string> listing(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

/// The temporary files the atomic writer leaves when it is killed.
std::vector<std::string> temporaries(const fs::path& dir) {
  std::vector<std::string> out;
  for (const std::string& n : listing(dir))
    if (n.starts_with(".") && n.find(".tmp") != std::string::npos) out.push_back(n);
  return out;
}

/// The penumbra executable running `args`, stdout and stderr to /dev/null.
class Child {
 public:
  explicit Child(const std::vector<std::string>& args) {
    std::vector<std::string> all{PENUMBRA_EXE};
    all.insert(all.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (std::string& a : all) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
    if (posix_spawn(&pid_, PENUMBRA_EXE, &fa, nullptr, argv.data(), environ) != 0) pid_ = -1;
    posix_spawn_file_actions_destroy(&fa);
  }
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;
  ~Child() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      wait();
    }
  }
  bool started() const { return pid_ > 0; }
  void signal(int sig) const { ::kill(pid_, sig); }
  /// Waits for the end; the raw wait status.
  int wait() {
    int status = 0;
    while (::waitpid(pid_, &status, 0) < 0 && errno == EINTR) {
    }
    pid_ = -1;
    return status;
  }

 private:
  pid_t pid_ = -1;
};

/// inotify on one folder: creations and writes of the files in it.
class FolderWatch {
 public:
  explicit FolderWatch(const fs::path& dir) : fd_(::inotify_init1(IN_NONBLOCK | IN_CLOEXEC)) {
    if (fd_ >= 0) ::inotify_add_watch(fd_, dir.c_str(), IN_CREATE | IN_MODIFY);
  }
  ~FolderWatch() {
    if (fd_ >= 0) ::close(fd_);
  }
  bool ok() const { return fd_ >= 0; }
  /// Waits up to `timeout` for a write to a file whose name starts with
  /// `prefix`; its name, or nothing.
  std::optional<std::string> first_write(const std::string& prefix, std::chrono::seconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    alignas(inotify_event) char buf[64 * 1024];
    while (std::chrono::steady_clock::now() < end) {
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, 100) <= 0) continue;
      const ssize_t n = ::read(fd_, buf, sizeof buf);
      for (ssize_t at = 0; at < n;) {
        const auto* e = reinterpret_cast<const inotify_event*>(buf + at);
        at += ssize_t(sizeof(inotify_event) + e->len);
        const std::string name = e->len ? e->name : "";
        if ((e->mask & IN_MODIFY) && name.starts_with(prefix)) return name;
      }
    }
    return std::nullopt;
  }

 private:
  int fd_;
};

const std::string kScene = test::source_path("scenes/box_on_floor.obj");

/// A mesh run writing about 1.2 MB in about a second; `max_edge` 0.5 gives a
/// small one for the earlier output.
std::vector<std::string> mesh_args(const std::string& out, const char* max_edge = "0.05") {
  return {"mesh", kScene, "-o", out, "--quiet", "--mesh", "uniform", "--max-edge", max_edge, "--bounces", "0"};
}

std::vector<std::string> render_args(const std::string& exr, const std::string& png, const char* size = "512") {
  return {"render", kScene, "-o",    exr,  "--png",    png,  "--quiet", "--mesh", "uniform",
          "--bounces", "0", "--width", size, "--height", size, "--spp", "1"};
}

/// Runs to the end; the exit status, or -1 when it did not exit normally.
int run(const std::vector<std::string>& args) {
  Child c(args);
  if (!c.started()) return -1;
  const int status = c.wait();
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

/// Starts `args`, stops the process at the first write to the temporary file
/// of `output`, checks while it is frozen that every file of `earlier` still
/// holds its bytes, then kills it. True when the process was caught mid-write
/// (false: it renamed before it could be stopped; the caller retries).
bool kill_mid_write(const std::vector<std::string>& args, const std::string& output,
                    const std::vector<std::pair<std::string, std::string>>& earlier) {
  const fs::path out(output);
  FolderWatch watch(out.parent_path());
  EXPECT_TRUE(watch.ok()) << std::strerror(errno);
  Child child(args);
  EXPECT_TRUE(child.started());
  const auto tmp = watch.first_write("." + out.filename().string() + ".tmp", std::chrono::seconds(300));
  EXPECT_TRUE(tmp.has_value()) << "the run never wrote a temporary file for " << output;
  if (!tmp) return false;
  child.signal(SIGSTOP);
  const fs::path tmp_path = out.parent_path() / *tmp;
  // Gone already: the writer finished and renamed between its first write
  // and the stop, so the output is rightly the new one; the caller retries.
  const bool caught = fs::exists(tmp_path);
  if (caught) {
    for (const auto& [path, bytes] : earlier) EXPECT_EQ(slurp(path), bytes) << path << " while the writer is frozen";
  }
  child.signal(SIGKILL);
  const int status = child.wait();
  if (!caught) return false;
  EXPECT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL);
  for (const auto& [path, bytes] : earlier) EXPECT_EQ(slurp(path), bytes) << path << " after the kill";
  return true;
}

TEST(AtomicOutputs, KilledMeshKeepsTheEarlierOutput) {
  TempDir dir;
  const std::string out = dir.file("out.ply");
  ASSERT_EQ(run(mesh_args(out, "0.5")), 0);
  const std::string earlier = slurp(out);
  ASSERT_GT(earlier.size(), 100u);
  bool caught = false;
  for (int attempt = 0; attempt < 5 && !caught; ++attempt) {
    caught = kill_mid_write(mesh_args(out), out, {{out, earlier}});
    ASSERT_FALSE(HasFailure());
    if (!caught) spit(out, earlier);  // it finished first: put the earlier output back
  }
  EXPECT_TRUE(caught) << "never stopped the writer before its rename";
  // What the kill leaves is a hidden temporary beside the output, never the output.
  for (const std::string& name : listing(dir.path()))
    EXPECT_TRUE(name == "out.ply" || name.starts_with(".out.ply.tmp")) << name;
  // A later run replaces the output as if nothing had happened.
  ASSERT_EQ(run(mesh_args(out)), 0);
  EXPECT_NE(slurp(out), earlier);
  EXPECT_EQ(slurp(out).rfind("ply\nformat binary_little_endian 1.0\n", 0), 0u);
}

TEST(AtomicOutputs, KilledRenderKeepsTheEarlierImages) {
  TempDir dir;
  const std::string exr = dir.file("out.exr"), png = dir.file("out.png");
  ASSERT_EQ(run(render_args(exr, png, "16")), 0);
  const std::string old_exr = slurp(exr), old_png = slurp(png);
  ASSERT_FALSE(old_exr.empty());
  ASSERT_FALSE(old_png.empty());
  bool caught = false;
  for (int attempt = 0; attempt < 5 && !caught; ++attempt) {
    caught = kill_mid_write(render_args(exr, png), exr, {{exr, old_exr}, {png, old_png}});
    ASSERT_FALSE(HasFailure());
    if (!caught) {
      spit(exr, old_exr);
      spit(png, old_png);
    }
  }
  EXPECT_TRUE(caught) << "never stopped the writer before its rename";
  for (const std::string& name : listing(dir.path()))
    EXPECT_TRUE(name == "out.exr" || name == "out.png" || name.starts_with(".out.exr.tmp")) << name;
}

// Killed at delays spread over a whole run, the output is always either the
// earlier file or the complete new one (the run is deterministic, so the new
// one is known to the byte), never a mixture or a truncation.
TEST(AtomicOutputs, KilledAtAnyMomentLeavesTheOldOrTheNewOutput) {
  TempDir dir;
  const std::string out = dir.file("out.ply"), fresh = dir.file("fresh.ply");
  ASSERT_EQ(run(mesh_args(out, "0.5")), 0);
  const std::string earlier = slurp(out);
  const auto start = std::chrono::steady_clock::now();
  ASSERT_EQ(run(mesh_args(fresh)), 0);
  const auto whole = std::chrono::steady_clock::now() - start;
  const std::string complete = slurp(fresh);
  ASSERT_NE(complete, earlier);
  int old_kept = 0, new_written = 0;
  for (double f : {0.05, 0.2, 0.4, 0.6, 0.8, 0.9, 0.95, 1.0, 1.1}) {
    for (const std::string& t : temporaries(dir.path())) fs::remove(dir.path() / t);
    spit(out, earlier);
    Child child(mesh_args(out));
    ASSERT_TRUE(child.started());
    std::this_thread::sleep_for(std::chrono::duration_cast<std::chrono::microseconds>(whole * f));
    child.signal(SIGKILL);
    child.wait();
    const std::string now = slurp(out);
    EXPECT_TRUE(now == earlier || now == complete)
        << "killed at " << f << " of the run: " << now.size() << " bytes, neither the old " << earlier.size()
        << " nor the new " << complete.size();
    old_kept += now == earlier;
    new_written += now == complete;
  }
  EXPECT_GT(old_kept, 0);  // the early kills at least
}

/// A tmpfs of `size` mounted on `dir` while alive (root or CAP_SYS_ADMIN).
class SmallDisk {
 public:
  SmallDisk(const fs::path& dir, const std::string& size) : dir_(dir) {
    fs::create_directories(dir);
    if (::mount("tmpfs", dir.c_str(), "tmpfs", MS_NOSUID | MS_NODEV, ("size=" + size).c_str()) == 0)
      mounted_ = true;
    else
      error_ = std::strerror(errno);
  }
  SmallDisk(const SmallDisk&) = delete;
  SmallDisk& operator=(const SmallDisk&) = delete;
  ~SmallDisk() {
    if (mounted_ && ::umount2(dir_.c_str(), 0) != 0) ::umount2(dir_.c_str(), MNT_DETACH);
  }
  bool mounted() const { return mounted_; }
  const std::string& error() const { return error_; }

 private:
  fs::path dir_;
  bool mounted_ = false;
  std::string error_;
};

/// Exactly one line: "penumbra: OUTPUT: ...No space left on device...".
void expect_one_line_disk_full(const test::RunResult& r, const std::string& output) {
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_TRUE(r.err.starts_with("penumbra: " + output + ": ")) << r.err;
  EXPECT_NE(r.err.find(std::strerror(ENOSPC)), std::string::npos) << r.err;
}

TEST(AtomicOutputs, FullDiskMeshIsOneLineAndKeepsTheEarlierOutput) {
  TempDir dir;
  const SmallDisk disk(dir.path() / "disk", "64k");
  if (!disk.mounted()) GTEST_SKIP() << "cannot mount a 64 KiB tmpfs (" << disk.error() << "): needs root";
  const std::string out = dir.file("disk/out.ply");
  ASSERT_EQ(run(mesh_args(out, "0.5")), 0);  // the earlier output fits
  const std::string earlier = slurp(out);
  const test::RunResult r = test::run_penumbra("mesh '" + kScene + "' -o '" + out +
                                                   "' --quiet --mesh uniform --max-edge 0.05 --bounces 0",
                                               dir);
  expect_one_line_disk_full(r, out);
  EXPECT_EQ(slurp(out), earlier);
  EXPECT_EQ(listing(dir.path() / "disk"), std::vector<std::string>{"out.ply"});
}

TEST(AtomicOutputs, FullDiskRenderIsOneLineAndKeepsTheEarlierImages) {
  TempDir dir;
  const SmallDisk disk(dir.path() / "disk", "64k");
  if (!disk.mounted()) GTEST_SKIP() << "cannot mount a 64 KiB tmpfs (" << disk.error() << "): needs root";
  const std::string exr = dir.file("disk/out.exr"), png = dir.file("disk/out.png");
  ASSERT_EQ(run(render_args(exr, png, "16")), 0);
  const std::string old_exr = slurp(exr), old_png = slurp(png);
  const test::RunResult r = test::run_penumbra("render '" + kScene + "' -o '" + exr + "' --png '" + png +
                                                   "' --quiet --mesh uniform --bounces 0 --width 512 "
                                                   "--height 512 --spp 1",
                                               dir);
  expect_one_line_disk_full(r, exr);
  EXPECT_EQ(slurp(exr), old_exr);
  EXPECT_EQ(slurp(png), old_png);
  EXPECT_EQ(listing(dir.path() / "disk"), (std::vector<std::string>{"out.exr", "out.png"}));
}

// All outputs of a run commit together: a render whose lit mesh does not
// fit on the disk leaves no new image either, though the image was written
// first and fitted.
TEST(AtomicOutputs, ALaterOutputFailingKeepsTheEarlierOnesOut) {
  TempDir dir;
  const SmallDisk disk(dir.path() / "disk", "256k");
  if (!disk.mounted()) GTEST_SKIP() << "cannot mount a 256 KiB tmpfs (" << disk.error() << "): needs root";
  const std::string exr = dir.file("disk/out.exr"), lit = dir.file("disk/lit.ply");
  const test::RunResult r = test::run_penumbra("render '" + kScene + "' -o '" + exr + "' --lit-mesh '" + lit +
                                                   "' --quiet --mesh uniform --max-edge 0.05 --bounces 0 --width 16 "
                                                   "--height 16 --spp 1",
                                               dir);
  expect_one_line_disk_full(r, lit);
  EXPECT_TRUE(listing(dir.path() / "disk").empty()) << "the EXR fitted, but its run failed: nothing lands";
}

// SIGINT and SIGTERM remove the temporaries of the outputs being written
// (SIGKILL cannot be caught: the tests above show it leaves only a hidden
// temporary beside the untouched output).
TEST(AtomicOutputs, TerminatedMidWriteLeavesNoTemporary) {
  for (int sig : {SIGTERM, SIGINT}) {
    TempDir dir;
    const std::string exr = dir.file("out.exr"), png = dir.file("out.png");
    ASSERT_EQ(run(render_args(exr, png, "16")), 0);
    const std::string old_exr = slurp(exr), old_png = slurp(png);
    bool caught = false;
    for (int attempt = 0; attempt < 5 && !caught; ++attempt) {
      FolderWatch watch(dir.path());
      ASSERT_TRUE(watch.ok());
      Child child(render_args(exr, png, "1024"));
      ASSERT_TRUE(child.started());
      const auto tmp = watch.first_write(".out.png.tmp", std::chrono::seconds(300));  // the EXR is staged by now
      ASSERT_TRUE(tmp.has_value());
      child.signal(SIGSTOP);
      caught = fs::exists(dir.path() / *tmp);
      child.signal(sig);
      child.signal(SIGCONT);
      const int status = child.wait();
      if (!caught) continue;  // it finished before the stop; try again
      EXPECT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == sig) << "signal " << sig;
    }
    EXPECT_TRUE(caught) << "never stopped the writer before its rename";
    EXPECT_EQ(listing(dir.path()), (std::vector<std::string>{"out.exr", "out.png"})) << "signal " << sig;
    EXPECT_EQ(slurp(exr), old_exr);
    EXPECT_EQ(slurp(png), old_png);
  }
}

}  // namespace
}  // namespace penumbra
