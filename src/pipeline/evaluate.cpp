#include "pipeline/evaluate.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <span>

#include <fmt/format.h>
#include <tbb/parallel_for.h>
#include <nlohmann/json.hpp>

#include "geometry/mesh_locator.h"
#include "geometry/polygon.h"
#include "io/atomic_file.h"
#include "meshing/backprojection.h"
#include "visibility/shaft.h"
#include "radiosity/direct.h"
#include "util/error.h"
#include "util/log.h"
#include "util/random.h"
#include "visibility/visibility.h"

namespace penumbra {
namespace {

/// One OBJ face: its scene polygons (several when a slightly non-planar face
/// was split into triangles) and the lit mesh's triangles on it.
struct Face {
  std::vector<int> polygons;
  std::vector<int> triangles;
  double area = 0;      // of the scene polygons
  double lit_area = 0;  // of the lit mesh's triangles
  bool receiver = false;
  bool reached = false;  // some light reaches one of its polygons directly
};

std::vector<Face> gather_faces(const Scene& s, const Mesh& lit, const std::string& lit_path,
                               const PairTable& pairs) {
  std::vector<Face> faces(std::size_t(std::max(s.obj_face_count, 0)));
  for (std::size_t p = 0; p < s.polygons.size(); ++p) {
    Face& f = faces.at(std::size_t(s.polygons[p].obj_face));
    f.polygons.push_back(int(p));
    f.area += s.polygons[p].area;
    f.receiver = f.receiver || !s.material_of(int(p)).emissive();
    for (int l : s.lights) f.reached = f.reached || pairs(l, int(p)) != PairClass::culled;
  }
  for (std::size_t t = 0; t < lit.triangle_count(); ++t) {
    const int face = lit.triangle_polygon[t];
    if (face < 0 || std::size_t(face) >= faces.size() || faces[std::size_t(face)].polygons.empty())
      throw InputError(lit_path, 0,
                       fmt::format("triangle {} lies on polygon {}, which is no face of {} ({} faces): "
                                   "the lit mesh was not made from this scene",
                                   t, face, s.path, s.obj_face_count));
    faces[std::size_t(face)].triangles.push_back(int(t));
    faces[std::size_t(face)].lit_area += lit.triangle_area(t);
  }
  return faces;
}

/// Every triangle vertex within `tol` of its face's plane, every receiver
/// face covered by triangles of its own area (to 1e-4: float coordinates move
/// areas by ~1e-6).
void check_fit(const Scene& s, const Mesh& lit, const std::string& lit_path, const std::vector<Face>& faces,
               double tol) {
  for (std::size_t fi = 0; fi < faces.size(); ++fi) {
    const Face& f = faces[fi];
    for (int t : f.triangles)
      for (int v : lit.triangles[std::size_t(t)]) {
        double d = HUGE_VAL;
        for (int p : f.polygons)
          d = std::min(
              d, std::abs(s.polygons[std::size_t(p)].plane.signed_distance(lit.positions[std::size_t(v)])));
        if (!(d <= tol))
          throw InputError(lit_path, 0,
                           fmt::format("triangle {} is {:.6g} off the plane of face {} ({}:{}): the lit mesh "
                                       "was not made from this scene",
                                       t, d, fi, s.path, s.polygons[std::size_t(f.polygons[0])].line));
      }
    if (f.receiver && !f.polygons.empty() && !(std::abs(f.lit_area - f.area) <= 1e-4 * f.area))
      throw InputError(
          lit_path, 0,
          fmt::format("its triangles on face {} ({}:{}) cover {:.6g} but the face's area is {:.6g}: "
                      "the lit mesh was not made from this scene",
                      fi, s.path, s.polygons[std::size_t(f.polygons[0])].line, f.lit_area, f.area));
  }
}

/// Vertices on receiver faces that no light reaches directly, holding light
/// beyond E (more than 1e-6 of the mesh's brightest vertex).
std::size_t count_indirect_vertices(const Scene& s, const Mesh& lit, const std::vector<Face>& faces) {
  if (lit.radiosity.size() != lit.vertex_count()) return 0;
  float peak = 0;
  for (const Rgb& b : lit.radiosity) peak = std::max(peak, b.max());
  std::vector<std::uint8_t> seen(lit.vertex_count(), 0);
  std::size_t n = 0;
  for (const Face& f : faces) {
    if (!f.receiver || f.reached) continue;
    const Rgb e = to_float(s.material_of(f.polygons[0]).emitted_radiosity());
    for (int t : f.triangles)
      for (int v : lit.triangles[std::size_t(t)])
        if (!seen[std::size_t(v)]++ && (lit.radiosity[std::size_t(v)] - e).max() > 1e-6f * peak) ++n;
  }
  return n;
}

/// The polygons to sample, each with its ear-clip triangles and areas.
struct Sampler {
  struct Piece {
    int polygon = 0;
    Vec3 a, b, c;
  };
  std::vector<Piece> pieces;
  std::vector<double> cumulative;  // of piece areas
  std::size_t receivers = 0;
  double area = 0;

  Sampler(const Scene& s, const std::vector<Face>& faces, bool direct_only) {
    for (const Face& f : faces) {
      if (!f.receiver || (direct_only && !f.reached)) continue;
      for (int p : f.polygons) {
        const ScenePolygon& poly = s.polygons[std::size_t(p)];
        if (s.material_of(p).emissive()) continue;
        ++receivers;
        for (const auto& tri : triangulate_polygon(poly.vertices)) {
          const Piece pc{p, poly.vertices[std::size_t(tri[0])], poly.vertices[std::size_t(tri[1])],
                         poly.vertices[std::size_t(tri[2])]};
          const double a = 0.5 * length(cross(pc.b - pc.a, pc.c - pc.a));
          if (!(a > 0)) continue;
          area += a;
          pieces.push_back(pc);
          cumulative.push_back(area);
        }
      }
    }
  }

  /// Point i: a piece chosen by area, then a uniform point in it.
  std::pair<int, Vec3> point(std::uint64_t seed, std::size_t i) const {
    Rng rng(hash_ids(seed, std::uint64_t(i), 0xe77a1));
    const double u = rng.uniform() * area;
    const std::size_t k = std::min<std::size_t>(
        std::size_t(std::upper_bound(cumulative.begin(), cumulative.end(), u) - cumulative.begin()),
        pieces.size() - 1);
    double s = rng.uniform(), t = rng.uniform();
    if (s + t > 1) s = 1 - s, t = 1 - t;
    const Piece& pc = pieces[k];
    return {pc.polygon, pc.a + (pc.b - pc.a) * s + (pc.c - pc.a) * t};
  }
};

struct PointResult {
  Vec3 position;
  int face = -1;
  RgbD mesh, exact;
  bool located = false, penumbra = false;
};

/// B_exact = E + rho * H_direct at p on receiver r, H_direct as the mesh stage
/// computes it (direct_at, the exact backprojection for partial pairs), and
/// whether some light is partly visible there.
RgbD exact_at(const Scene& s, const Vec3& p, int r, const Visibility& vis, const PairTable& pairs,
              const DirectOptions& exact, bool& penumbra) {
  const Material& m = s.material_of(r);
  return m.emitted_radiosity() + to_double(m.reflectance) * direct_at(s, p, r, vis, pairs, exact, 0, &penumbra);
}

ErrorFigures figures(const std::vector<PointResult>& res, bool penumbra_only, double mean_exact) {
  ErrorFigures f;
  double sum = 0, sum2 = 0;
  for (const PointResult& r : res) {
    if (!r.located || (penumbra_only && !r.penumbra)) continue;
    ++f.points;
    for (int c = 0; c < 3; ++c) {
      const double e = std::abs(r.mesh[c] - r.exact[c]);
      sum += e;
      sum2 += e * e;
      f.max_abs = std::max(f.max_abs, e);
    }
  }
  if (f.points == 0) return f;
  const double n = 3.0 * double(f.points);
  f.mean_abs = sum / n;
  f.rms = std::sqrt(sum2 / n);
  if (mean_exact > 0)
    f.l1 = f.mean_abs / mean_exact, f.l2 = f.rms / mean_exact, f.max = f.max_abs / mean_exact;
  return f;
}

}  // namespace

namespace {

/// Locates and measures every point (in parallel; each point's random
/// numbers come from its index, so the result is the same at any threads).
std::vector<PointResult> measure_points(const Scene& s, const Mesh& lit, const std::vector<Face>& faces,
                                        const Sampler& sampler, const PairTable& pairs,
                                        const EvaluateOptions& options, double tol) {
  const auto vis = build_scene_visibility(s);
  const DirectOptions exact = exact_direct_options(s, pairs);
  std::vector<std::unique_ptr<MeshLocator>> locators(faces.size());
  for (std::size_t f = 0; f < faces.size(); ++f)
    if (faces[f].receiver && !faces[f].polygons.empty())
      locators[f] = std::make_unique<MeshLocator>(
          lit, Frame::from_polygon(s.polygons[std::size_t(faces[f].polygons[0])].vertices),
          faces[f].triangles);
  std::vector<PointResult> res(options.points);
  Progress progress("error", options.points);
  tbb::parallel_for(std::size_t(0), options.points, [&](std::size_t i) {
    const auto [r, p] = sampler.point(options.seed, i);
    PointResult& out = res[i];
    out.position = p;
    out.face = s.polygons[std::size_t(r)].obj_face;
    const auto hit = locators[std::size_t(out.face)]->locate(p, tol);
    if (hit.triangle >= 0) {
      out.located = true;
      const auto& tri = lit.triangles[std::size_t(hit.triangle)];
      for (int k = 0; k < 3; ++k)
        out.mesh += to_double(lit.radiosity[std::size_t(tri[std::size_t(k)])]) * hit.l[k];
      out.exact = exact_at(s, p, r, *vis, pairs, exact, out.penumbra);
    }
    progress.advance();
  });
  progress.done();
  return res;
}

/// The figures over the located points, in index order (thread independent).
void summarise(const std::vector<PointResult>& res, Evaluation& e) {
  std::size_t located = 0;
  double sum = 0, worst = -1;
  for (const PointResult& r : res) {
    if (!r.located) {
      ++e.unlocated;
      continue;
    }
    ++located;
    sum += r.exact.sum();
    for (int c = 0; c < 3; ++c)
      if (std::abs(r.mesh[c] - r.exact[c]) > worst) {
        worst = std::abs(r.mesh[c] - r.exact[c]);
        e.worst = {r.position, r.face, r.mesh, r.exact};
      }
  }
  e.mean_exact = located ? sum / (3.0 * double(located)) : 0;
  e.overall = figures(res, false, e.mean_exact);
  e.penumbra = figures(res, true, e.mean_exact);
}

}  // namespace

Evaluation evaluate_lit_mesh(const Scene& s, const Mesh& lit, const std::string& lit_path,
                             const EvaluateOptions& options) {
  Timer timer;
  if (s.lights.empty())
    throw InputError(s.path, 0, "the scene has no emissive material (Ke): no direct light to measure");
  if (options.points == 0) throw InputError(s.path, 0, "no points to measure at (--points 0)");
  if (lit.radiosity.size() != lit.vertex_count())
    throw InputError(lit_path, 0, "has no radiosity_r/g/b or red/green/blue per vertex");
  // PLY coordinates are float to 1e-6 of the scene's size (io/ply.h):
  // ten times that is still far below any element.
  const double tol = 1e-5 * s.size();
  const PairTable pairs(s);
  const std::vector<Face> faces = gather_faces(s, lit, lit_path, pairs);
  check_fit(s, lit, lit_path, faces, tol);
  const Sampler sampler(s, faces, options.direct_only);
  if (sampler.pieces.empty()) throw InputError(s.path, 0, "has no receiver to measure on");

  Evaluation e;
  e.requested = options.points;
  e.receivers = sampler.receivers;
  e.receiver_area = sampler.area;
  summarise(measure_points(s, lit, faces, sampler, pairs, options, tol), e);
  // A lit mesh of this scene covers every receiver to float precision: more
  // than a few misses mean it belongs to another scene.
  if (e.unlocated > std::max<std::size_t>(10, options.points / 1000))
    throw InputError(
        lit_path, 0,
        fmt::format("{} of {} points on the receivers of {} lie on none of its triangles: the lit "
                    "mesh was not made from this scene",
                    e.unlocated, options.points, s.path));
  e.indirect_vertices = count_indirect_vertices(s, lit, faces);
  if (e.indirect_vertices > 0)
    log_warning(
        "{}: {} vertices on surfaces no light reaches directly carry light: the lit mesh holds indirect "
        "light (made without --bounces 0?), which the exact direct reference has not",
        lit_path, e.indirect_vertices);
  e.seconds = timer.seconds();
  return e;
}

namespace {

nlohmann::json to_json(const ErrorFigures& f) {
  return {{"points", f.points},
          {"l1", f.l1},
          {"l2", f.l2},
          {"max", f.max},
          {"mean_abs_W_m2", f.mean_abs},
          {"rms_W_m2", f.rms},
          {"max_abs_W_m2", f.max_abs}};
}

}  // namespace

void write_evaluation(const std::string& path, const Evaluation& e, const std::string& scene_path,
                      const std::string& lit_path, const EvaluateOptions& options) {
  nlohmann::json j;
  j["penumbra_version"] = PENUMBRA_VERSION;
  j["command"] = "error";
  j["scene"] = scene_path;
  j["lit_mesh"] = lit_path;
  j["points_requested"] = options.points;
  j["seed"] = options.seed;
  j["direct_only"] = options.direct_only;
  j["receivers"] = e.receivers;
  j["receiver_area"] = e.receiver_area;
  j["mean_exact_B_W_m2"] = e.mean_exact;
  j["overall"] = to_json(e.overall);
  j["penumbra"] = to_json(e.penumbra);
  j["worst"] = {{"position", {e.worst.position.x, e.worst.position.y, e.worst.position.z}},
                {"face", e.worst.face},
                {"mesh_B", {e.worst.mesh.r, e.worst.mesh.g, e.worst.mesh.b}},
                {"exact_B", {e.worst.exact.r, e.worst.exact.g, e.worst.exact.b}}};
  j["unlocated"] = e.unlocated;
  j["indirect_vertices"] = e.indirect_vertices;
  j["seconds"] = e.seconds;
  write_file_atomically(path, j.dump(2) + "\n");
}

std::string evaluation_summary(const Evaluation& e) {
  return fmt::format(
      "error: {} points, {} in the penumbra; relative to mean exact B {:.6g} W/m^2: L1 {:.4g} L2 {:.4g} max "
      "{:.4g}; "
      "penumbra L1 {:.4g} L2 {:.4g} max {:.4g}",
      e.overall.points, e.penumbra.points, e.mean_exact, e.overall.l1, e.overall.l2, e.overall.max,
      e.penumbra.l1, e.penumbra.l2, e.penumbra.max);
}

}  // namespace penumbra
