// Shared by the libFuzzer harnesses of tools/fuzz/ (built by tools/fuzz.sh).
//
// The contract every harness checks: bad input ends in a penumbra::InputError
// that names the file; anything else (another exception, a crash, a sanitizer
// report, a hang, a NaN or Inf in what loaded successfully) is a bug, reported
// by aborting so that libFuzzer saves the input.
#pragma once

#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <fstream>
#include <string>
#include <string_view>

#include "scene/scene.h"
#include "util/error.h"
#include "util/log.h"

namespace penumbra::fuzz {

[[noreturn]] inline void bug(const std::string& what) {
  std::fprintf(stderr, "\n==penumbra-fuzz== BUG: %s\n", what.c_str());
  std::fflush(stderr);
  std::abort();
}

inline void expect(bool ok, const std::string& what) {
  if (!ok) bug(what);
}

/// A private folder for the files a harness hands to the loader (it takes
/// paths), removed at exit. One per process, so parallel fuzzers never share.
class FuzzDir {
 public:
  FuzzDir() {
    // In $PENUMBRA_FUZZ_DIR (tools/fuzz.sh removes it: a crash or a timeout
    // ends the process without destructors), else in memory when possible: a
    // disk-backed /tmp makes every run wait on I/O.
    const char* env = std::getenv("PENUMBRA_FUZZ_DIR");
    const char* base = env && *env ? env : ::access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp";
    std::string tmpl = std::string(base) + "/penumbra-fuzz-XXXXXX";
    if (!::mkdtemp(tmpl.data())) bug("mkdtemp failed");
    path_ = tmpl;
    set_log_level(LogLevel::error);  // the loader's warnings would flood stderr
  }
  ~FuzzDir() {
    for (const char* name : {"scene.obj", "scene.mtl", "lit.ply", "lit.gltf", "image.exr", "image.png"})
      ::unlink(file(name).c_str());
    ::rmdir(path_.c_str());
  }
  std::string file(const std::string& name) const { return path_ + "/" + name; }
  std::string write(const std::string& name, std::string_view bytes) const {
    const std::string p = file(name);
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), std::streamsize(bytes.size()));
    if (!out) bug("cannot write " + p);
    return p;
  }

 private:
  std::string path_;
};

inline bool finite(const Vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }
inline bool finite(const Rgb& c) { return std::isfinite(c.r) && std::isfinite(c.g) && std::isfinite(c.b); }

/// What a loaded scene promises to the pipeline (scene.h, obj_loader.h).
inline void check_scene(const Scene& s) {
  expect(!s.polygons.empty(), "loaded scene has no polygons");
  expect(s.obj_face_count >= 1, "obj_face_count < 1");
  expect(finite(s.bounds.lo) && finite(s.bounds.hi), "scene bounds not finite");
  expect(std::isfinite(s.size()), "scene size not finite");
  const SceneTolerances tol = SceneTolerances::of(s);
  expect(std::isfinite(tol.length) && tol.length > 0, "length tolerance not finite and positive");
  expect(std::isfinite(tol.planarity) && tol.planarity > 0, "planarity tolerance not finite and positive");
  for (const Material& m : s.materials) {
    expect(finite(m.reflectance) && finite(m.emission), "material '" + m.name + "' not finite");
    for (float c : {m.reflectance.r, m.reflectance.g, m.reflectance.b})
      expect(c >= 0 && c < 1, "Kd outside [0, 1) in material '" + m.name + "'");
    for (float c : {m.emission.r, m.emission.g, m.emission.b})
      expect(c >= 0, "negative Ke in material '" + m.name + "'");
  }
  for (const ScenePolygon& p : s.polygons) {
    const std::string at = " (polygon of OBJ face " + std::to_string(p.obj_face) + ")";
    expect(p.vertices.size() >= 3, "polygon with fewer than 3 vertices" + at);
    for (const Vec3& v : p.vertices) expect(finite(v), "non-finite vertex" + at);
    expect(finite(p.normal) && std::abs(length(p.normal) - 1) < 1e-9, "normal not a unit vector" + at);
    expect(std::isfinite(p.area) && p.area > 0, "area not finite and positive" + at);
    expect(finite(p.centroid) && finite(p.plane.normal) && std::isfinite(p.plane.offset), "centroid or plane" + at);
    expect(p.material >= 0 && std::size_t(p.material) < s.materials.size(), "material index" + at);
    expect(p.obj_face >= 0 && p.obj_face < s.obj_face_count, "obj_face index" + at);
    expect(p.line >= 1, "polygon without a line" + at);
  }
  for (int l : s.lights) {
    expect(l >= 0 && std::size_t(l) < s.polygons.size(), "light index out of range");
    expect(s.material_of(l).emissive(), "light that does not emit");
  }
}

/// Runs `load`; an InputError must name a file starting with `file_prefix`
/// and say what is wrong; any other exception is a bug.
template <class F>
void expect_clean(const std::string& file_prefix, F load) {
  try {
    load();
  } catch (const InputError& e) {
    expect(e.file().starts_with(file_prefix), std::string("InputError names an unexpected file: ") + e.what());
    expect(!e.message().empty() && e.line() >= 0, std::string("InputError without a message: ") + e.what());
    expect(std::string_view(e.what()).find('\n') == std::string_view::npos,
           std::string("InputError of more than one line: ") + e.what());
  } catch (const std::exception& e) {
    bug(std::string("exception other than InputError: ") + e.what());
  } catch (...) {
    bug("non-standard exception");
  }
}

}  // namespace penumbra::fuzz
