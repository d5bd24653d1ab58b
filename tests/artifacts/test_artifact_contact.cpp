// Artifact E, unresolved discontinuities: where an object rests on a
// receiver the radiosity jumps (dark under it, lit beside it); a mesh that
// does not have the contact line as an edge smears the jump over the
// elements it cuts, so light leaks under the object and shadow leaks out.
// On contact_box (a box resting on the floor, direct light only) the test
// checks that every contact (D0) line of the floor is a union of mesh edges
// with vertex copies on both sides, and that the reconstructed radiosity 1 mm
// to either side of it is the exact direct light there.
#include <gtest/gtest.h>

#include <iomanip>
#include <set>
#include <sstream>
#include <tuple>

#include "artifact_util.h"
#include "support/ratchet.h"

namespace penumbra {
namespace {

using namespace artifact;

/// The box's bottom edges: edges of its faces with both ends on the floor.
std::vector<std::array<Vec3, 2>> contact_lines(const Scene& scene, const std::vector<int>& box) {
  std::vector<std::array<Vec3, 2>> out;
  for (int p : box) {
    const auto& v = scene.polygons[std::size_t(p)].vertices;
    for (std::size_t i = 0; i < v.size(); ++i) {
      const Vec3 &a = v[i], &b = v[(i + 1) % v.size()];
      if (a.y == 0 && b.y == 0) out.push_back({a, b});
    }
  }
  return out;
}

struct Topology {
  double covered = 0;  // fraction of the lines' length that floor mesh edges cover
  double split = 0;    // fraction of those edges with a copy (same ends, other vertices) on the other side
  std::size_t edges = 0;
};

/// Which floor mesh edges lie on the contact lines, and whether each has a
/// twin: the edge between the other copies of its ends.
Topology topology(const Mesh& m, const std::vector<std::array<Vec3, 2>>& lines) {
  const double tol = 1e-6;  // the PLY's float coordinates
  std::set<std::pair<int, int>> edges;
  for (std::size_t t = 0; t < m.triangle_count(); ++t) {
    if (m.triangle_polygon[t] != 0) continue;
    for (int k = 0; k < 3; ++k) {
      const int a = m.triangles[t][std::size_t(k)], b = m.triangles[t][std::size_t((k + 1) % 3)];
      edges.insert({std::min(a, b), std::max(a, b)});
    }
  }
  Topology f;
  double total = 0, covered = 0;
  std::size_t twinned = 0;
  for (const auto& [a, b] : lines) {
    const double len = distance(a, b);
    total += len;
    const Vec3 dir = (b - a) / len;
    std::vector<std::pair<double, double>> iv;
    std::map<std::pair<long long, long long>, int> by_position;  // the edge's ends along the line, in um
    for (const auto& [i, j] : edges) {
      const Vec3 &p = m.positions[std::size_t(i)], &q = m.positions[std::size_t(j)];
      if (segment_distance(a, b, p) > tol || segment_distance(a, b, q) > tol) continue;
      const double s0 = std::min(dot(p - a, dir), dot(q - a, dir)), s1 = std::max(dot(p - a, dir), dot(q - a, dir));
      iv.push_back({s0, s1});
      ++f.edges;
      ++by_position[{std::llround(s0 * 1e6), std::llround(s1 * 1e6)}];
    }
    for (const auto& [key, n] : by_position) twinned += n >= 2 ? std::size_t(n) : 0;
    std::sort(iv.begin(), iv.end());
    double reach = 0;
    for (const auto& [s0, s1] : iv) {
      covered += std::max(0.0, std::min(s1, len) - std::max(s0, reach));
      reach = std::max(reach, s1);
    }
  }
  f.covered = covered / total;
  f.split = f.edges ? double(twinned) / double(f.edges) : 0.0;
  return f;
}

/// The reconstructed and exact radiosity 1 mm to either side of the lines
/// at 40 points along each (at (k + 1/2) / 40 of its length).
struct Beside {
  int line = 0;
  double t = 0;                         // along the line, 0..1
  double outside = 0, inside = 0;       // exact (inside: under the box)
  double rec_out = 0, rec_in = 0;       // reconstructed
  double open = 0;                      // the unoccluded light outside
};

std::vector<Beside> beside(const Mesh& m, const Scene& scene, const ExactDirect& truth,
                           const std::vector<std::array<Vec3, 2>>& lines) {
  const Reconstruction rec(m, scene.polygons[0], 0);
  std::vector<Beside> out;
  for (std::size_t l = 0; l < lines.size(); ++l) {
    const auto& [a, b] = lines[l];
    const Vec3 dir = normalize(b - a);
    Vec3 away{dir.z, 0, -dir.x};  // horizontal, normal to the line; made to point away from the box
    if (truth.radiosity(0, (a + b) * 0.5 + away * 1e-3) == 0) away = away * -1.0;
    for (int k = 0; k < 40; ++k) {
      Beside s;
      s.line = int(l);
      s.t = (k + 0.5) / 40;
      const Vec3 x = a + (b - a) * s.t, xo = x + away * 1e-3, xi = x - away * 1e-3;
      std::tie(s.outside, s.open) = truth.radiosity_pair(0, xo);
      s.inside = truth.radiosity(0, xi);
      s.rec_out = rec.at(xo).value_or(HUGE_VAL);
      s.rec_in = rec.at(xi).value_or(HUGE_VAL);
      out.push_back(s);
    }
  }
  return out;
}

/// Largest |B_rec - B_exact| on either side over the samples with
/// t in [t0, 1 - t0], relative to the unoccluded light there.
double side_error(const std::vector<Beside>& samples, double t0, std::string* where = nullptr) {
  double worst = 0;
  for (const Beside& s : samples) {
    if (s.t < t0 || s.t > 1 - t0) continue;
    const double e = std::max(std::abs(s.rec_out - s.outside), std::abs(s.rec_in - s.inside)) / s.open;
    if (e > worst && where) {
      std::ostringstream os;
      os << std::setprecision(3) << "line " << s.line << " at t = " << s.t << ": outside " << s.rec_out << " vs exact "
         << s.outside << ", under the box " << s.rec_in << " vs " << s.inside << " (unoccluded " << s.open << ")";
      *where = os.str();
    }
    worst = std::max(worst, e);
  }
  return worst;
}

struct Case {
  Scene scene;
  std::vector<std::array<Vec3, 2>> lines;
  Mesh disc, uniform;
  std::size_t disc_vertices = 0, uniform_vertices = 0;
  std::vector<Beside> disc_beside, uniform_beside;
};

const Case& contact_case() {
  static const Case c = [] {
    Case c;
    const std::string obj = scene_path("contact_box");
    c.scene = load_obj(obj);
    const ExactDirect truth(c.scene, scene_info("contact_box").bodies);
    c.lines = contact_lines(c.scene, scene_info("contact_box").bodies[0]);
    test::TempDir dir;
    c.disc = penumbra_mesh(obj, "--bounces 0 --max-edge 0.25", dir, "disc");
    c.disc_vertices = vertices_on(c.disc, 0);
    Matched u = matched_uniform(obj, "--bounces 0", 0, c.disc_vertices, 0.25 * std::sqrt(865.0 / double(c.disc_vertices)), dir);
    c.uniform = std::move(u.mesh);
    c.uniform_vertices = u.vertices;
    c.disc_beside = beside(c.disc, c.scene, truth, c.lines);
    c.uniform_beside = beside(c.uniform, c.scene, truth, c.lines);
    return c;
  }();
  return c;
}

TEST(ArtifactUnresolvedDiscontinuities, ContactLinesAreMeshEdgesSplitIntoTwoSides) {
  const Case& c = contact_case();
  ASSERT_EQ(c.lines.size(), 4u);
  EXPECT_NEAR(double(c.uniform_vertices), double(c.disc_vertices), 0.1 * double(c.disc_vertices));
  const Topology d = topology(c.disc, c.lines), u = topology(c.uniform, c.lines);
  std::ostringstream os;
  os << "E contact lines as mesh edges: length covered / edges with a twin: discontinuity " << d.covered << " / "
     << d.split << " (" << d.edges << " edges, " << c.disc_vertices << " floor vertices), uniform " << u.covered
     << " / " << u.split << " (" << u.edges << " edges, " << c.uniform_vertices << ")";
  figure(os.str());
  EXPECT_GT(d.covered, 0.9999);
  EXPECT_EQ(d.split, 1.0);
  EXPECT_LT(u.covered, 0.5) << "the uniform mesh must show the artifact the test is for";
}

/// The worst error beside the contact lines (from t0 to 1 - t0 along each,
/// see side_error) of the discontinuity mesh (d, at wd) and the uniform one
/// (u, at wu), reported as a figure of the `span` of the lines.
struct SideErrors {
  double d = 0, u = 0;
  std::string wd, wu;
};
SideErrors side_errors(double t0, const std::string& span) {
  const Case& c = contact_case();
  SideErrors e;
  e.d = side_error(c.disc_beside, t0, &e.wd);
  e.u = side_error(c.uniform_beside, t0, &e.wu);
  figure("E value beside the contact lines (" + span + "), worst error / unoccluded light: discontinuity " +
         std::to_string(e.d) + " (" + e.wd + "), uniform " + std::to_string(e.u) + " (" + e.wu + ")");
  return e;
}

TEST(ArtifactUnresolvedDiscontinuities, ExactValueOnEachSideOfTheContactLines) {
  // 1 mm beside the middle half of each line (away from the corners, see
  // the next test), within 2 % of the unoccluded light of the exact value:
  // lit beside the box, dark under it. Measured: discontinuity 0.19 %,
  // uniform 40 % (the light under the box).
  const SideErrors e = side_errors(0.25, "middle half");
  EXPECT_LT(e.d, 0.02);
  EXPECT_GT(e.u, 0.02) << "the uniform mesh must show the artifact the test is for";
}

TEST(ArtifactUnresolvedDiscontinuities, ExactValueBesideTheContactCorners) {
  // The same along the whole lines. At a corner of the footprint the light
  // outside is discontinuous by direction: the shadow lines of the box's
  // vertical edge fan out from the corner, dark on one face's side, lit on
  // the other's. The mesh gives each triangle of the 270-degree fan outside
  // its own copy of the corner, evaluated a hair inside that triangle.
  // Measured: discontinuity 2.0 % (0.0333 against 0.0133 W/m^2 beside the
  // shadowed face, at t = 0.988 along line 1), uniform 39 %; with one copy
  // for the whole fan (evaluated along its mean direction) 30 %, earlier 37 %.
  const SideErrors e = side_errors(0, "whole lines");
  constexpr double kTarget = 0.02, kToday = 0.0201;
  EXPECT_GT(e.u, kTarget) << "the uniform mesh must show the artifact the test is for";
  // What light still leaks beside a corner: a ratchet on today's level.
  test::ratchet_at_most("light leaking beside the contact-footprint corners, worst error / unoccluded light (" +
                            e.wd + ")",
                        e.d, kToday, 1.1, kTarget);
}

}  // namespace
}  // namespace penumbra
