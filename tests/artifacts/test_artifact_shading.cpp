// Artifact D, inappropriate shading discontinuities: a jump in the shading
// where the true radiosity is continuous. It comes from vertex copies that
// disagree (a split that is not a contact line, or the two copies of a seam
// between coplanar polygons getting different values) and from T-vertices
// (a vertex of one polygon on the edge of its neighbour, whose
// interpolation there differs: a crack in the shading). On tiled_floor (a
// floor of three coplanar tiles meeting at a T-junction, walls, a box
// standing across the seams), from the lit mesh of `penumbra mesh`:
//  - no T-vertex between neighbouring polygons (every vertex on a shared
//    stretch of outline has a vertex of the neighbour at its position) and
//    no crack inside a polygon (an edge used by one triangle only lies on the
//    outline or on a contact line, or comes from a contact corner, whose fan
//    of triangles outside has a copy per triangle: the light's limit there
//    depends on the direction);
//  - vertex copies inside a polygon only on contact (D0) lines;
//  - across the seams between coplanar tiles, off the contact lines, the
//    copies at each position have one value.
#include <gtest/gtest.h>

#include <iomanip>
#include <set>
#include <sstream>

#include "artifact_util.h"

namespace penumbra {
namespace {

using namespace artifact;

constexpr double kTol = 1e-6;  // positions: the PLY's float coordinates
const std::vector<int> kTiles{0, 1, 2};
const std::vector<int> kBox{6, 7, 8, 9, 10};

using Segment = std::array<Vec3, 2>;

bool on_segment(const Segment& s, const Vec3& x) { return segment_distance(s[0], s[1], x) <= kTol; }
bool on_line(const Segment& s, const Vec3& x) { return length(cross(x - s[0], normalize(s[1] - s[0]))) <= kTol; }
bool on_any(const std::vector<Segment>& segs, const Vec3& x) {
  for (const Segment& s : segs)
    if (on_segment(s, x)) return true;
  return false;
}

std::vector<Segment> outline(const ScenePolygon& p) {
  std::vector<Segment> out;
  for (std::size_t i = 0; i < p.vertices.size(); ++i) out.push_back({p.vertices[i], p.vertices[(i + 1) % p.vertices.size()]});
  return out;
}

/// The contact lines: edges of the box's faces lying on the floor (y = 0).
std::vector<Segment> contact_lines(const Scene& scene) {
  std::vector<Segment> out;
  for (int p : kBox)
    for (const Segment& s : outline(scene.polygons[std::size_t(p)]))
      if (s[0].y == 0 && s[1].y == 0) out.push_back(s);
  return out;
}

/// The part of outline edge a that lies on outline edge b (collinear overlap), if any.
std::optional<Segment> overlap(const Segment& a, const Segment& b) {
  if (!on_line(b, a[0]) || !on_line(b, a[1])) return std::nullopt;
  const Vec3 d = normalize(a[1] - a[0]);
  const double len = distance(a[0], a[1]);
  double s0 = dot(b[0] - a[0], d), s1 = dot(b[1] - a[0], d);
  if (s0 > s1) std::swap(s0, s1);
  s0 = std::max(s0, 0.0);
  s1 = std::min(s1, len);
  if (s1 - s0 <= kTol) return std::nullopt;
  return Segment{a[0] + d * s0, a[0] + d * s1};
}

struct Shading {
  std::size_t t_vertices = 0;     // vertices on a shared stretch with no neighbour vertex there
  std::size_t cracks = 0;         // open edges inside a polygon, off the outline and the contact lines
  std::size_t corner_fan_edges = 0;  // open edges from a contact corner's per-triangle copies (expected)
  std::size_t stray_splits = 0;   // positions with copies inside a polygon off the contact lines
  std::size_t seam_positions = 0; // positions compared across coplanar seams
  double worst_jump = 0;          // largest |B_p - B_q| there, relative to the floor's peak
  std::string where;
  std::size_t bad() const { return t_vertices + cracks + stray_splits; }
};

/// The vertices each polygon's triangles use, by polygon.
std::vector<std::vector<std::size_t>> used_vertices(const Mesh& m, std::size_t np) {
  std::vector<std::vector<std::size_t>> verts(np);
  std::vector<char> used(m.vertex_count(), 0);
  for (const auto& t : m.triangles)
    for (int v : t) used[std::size_t(v)] = 1;
  for (std::size_t v = 0; v < m.vertex_count(); ++v)
    if (used[v]) verts[std::size_t(m.vertex_polygon[v])].push_back(v);
  return verts;
}

/// What the checks read: the mesh, the scene, its contact lines, each
/// polygon's vertices and the tiles' peak radiosity.
struct MeshView {
  const Mesh& m;
  const Scene& scene;
  std::vector<Segment> contacts;
  std::vector<std::vector<std::size_t>> verts;
  double peak = 0;

  MeshView(const Mesh& mesh, const Scene& s)
      : m(mesh), scene(s), contacts(contact_lines(s)), verts(used_vertices(mesh, s.polygons.size())) {
    for (int t : kTiles)
      for (std::size_t v : verts[std::size_t(t)]) peak = std::max(peak, double(m.radiosity[v].r));
  }
  std::size_t polygon_count() const { return scene.polygons.size(); }
  /// The vertices of polygon p at position x.
  std::vector<std::size_t> at(int p, const Vec3& x) const {
    std::vector<std::size_t> out;
    for (std::size_t v : verts[std::size_t(p)])
      if (distance(m.positions[v], x) <= kTol) out.push_back(v);
    return out;
  }
};

bool is_tile(std::size_t p) { return std::find(kTiles.begin(), kTiles.end(), int(p)) != kTiles.end(); }

/// Seam vertex v of polygon p against its copies `there` on polygon q: the
/// largest jump so far, and where it is.
void compare_seam_copies(const MeshView& mv, std::size_t p, std::size_t q, std::size_t v,
                         const std::vector<std::size_t>& there, Shading& f) {
  const Mesh& m = mv.m;
  const Vec3& x = m.positions[v];
  ++f.seam_positions;
  for (std::size_t w : there) {
    const double jump = std::abs(double(m.radiosity[v].r) - double(m.radiosity[w].r)) / mv.peak;
    if (jump > f.worst_jump) {
      std::ostringstream os;
      os << " worst jump at " << x << " between polygons " << p << " and " << q << ": " << m.radiosity[v].r
         << " vs " << m.radiosity[w].r << ";";
      f.where = os.str();
    }
    f.worst_jump = std::max(f.worst_jump, jump);
  }
}

/// Polygon p's vertices on the stretch it shares with polygon q: a T-vertex
/// where q has none, else (between coplanar tiles, off the contact lines,
/// once per pair) the seam's copies compared.
void check_shared_stretch(const MeshView& mv, std::size_t p, std::size_t q, const Segment& shared, bool coplanar,
                          Shading& f, std::ostringstream& where) {
  for (std::size_t v : mv.verts[p]) {
    const Vec3& x = mv.m.positions[v];
    if (!on_segment(shared, x)) continue;
    const auto there = mv.at(int(q), x);
    if (there.empty()) {
      if (++f.t_vertices <= 3) where << " T-vertex " << x << " of polygon " << p << " on polygon " << q << ";";
      continue;
    }
    if (!coplanar || p > q || on_any(mv.contacts, x)) continue;
    compare_seam_copies(mv, p, q, v, there, f);
  }
}

/// 1. T-vertices on shared stretches of outline, both ways round; 3. seams
/// between coplanar tiles: one value at each position.
void check_outline_joins(const MeshView& mv, Shading& f, std::ostringstream& where) {
  const std::size_t np = mv.polygon_count();
  for (std::size_t p = 0; p < np; ++p)
    for (std::size_t q = 0; q < np; ++q) {
      if (p == q) continue;
      const bool coplanar = is_tile(p) && is_tile(q);
      for (const Segment& a : outline(mv.scene.polygons[p]))
        for (const Segment& b : outline(mv.scene.polygons[q]))
          if (const auto shared = overlap(a, b)) check_shared_stretch(mv, p, q, *shared, coplanar, f, where);
    }
}

using EdgeUse = std::map<std::pair<int, int>, int>;

/// How many triangles use each edge, by polygon.
std::vector<EdgeUse> edge_uses(const Mesh& m, std::size_t np) {
  std::vector<EdgeUse> edge_use(np);
  for (std::size_t t = 0; t < m.triangle_count(); ++t)
    for (int k = 0; k < 3; ++k) {
      const int a = m.triangles[t][std::size_t(k)], b = m.triangles[t][std::size_t((k + 1) % 3)];
      ++edge_use[std::size_t(m.triangle_polygon[t])][{std::min(a, b), std::max(a, b)}];
    }
  return edge_use;
}

/// 2. Positions of polygon p with copies off the contact lines.
void count_stray_splits(const MeshView& mv, std::size_t p, Shading& f, std::ostringstream& where) {
  std::set<std::size_t> seen;
  for (std::size_t v : mv.verts[p]) {
    if (seen.count(v)) continue;
    const Vec3& x = mv.m.positions[v];
    const auto copies = mv.at(int(p), x);
    for (std::size_t c : copies) seen.insert(c);
    if (copies.size() > 1 && !on_any(mv.contacts, x))
      if (++f.stray_splits <= 3) where << " split " << x << " in polygon " << p << ";";
  }
}

/// A corner of the contact lines: the end of one, or where two meet at an
/// angle (a footprint's corner). The light's limit there depends on the
/// direction it is approached from, and the mesher gives each triangle of
/// the fan outside a corner its own copy.
bool contact_corner(const MeshView& mv, const Vec3& x) {
  std::vector<Vec3> directions;
  for (const Segment& r : mv.contacts)
    for (int k = 0; k < 2; ++k)
      if (distance(r[std::size_t(k)], x) <= kTol) directions.push_back(normalize(r[std::size_t(1 - k)] - x));
  if (directions.size() == 1) return true;
  for (std::size_t i = 0; i < directions.size(); ++i)
    for (std::size_t j = i + 1; j < directions.size(); ++j)
      if (length(cross(directions[i], directions[j])) > 1e-6) return true;
  return false;
}

/// 4. Edges of polygon p used by one triangle only, off its outline and the
/// contact lines, but those from a contact corner's copies (counted apart):
/// an edge of a corner's fan, whose neighbour across it uses another copy
/// of the corner and so an edge of its own at the same two positions.
void count_cracks(const MeshView& mv, std::size_t p, const EdgeUse& edge_use, Shading& f, std::ostringstream& where) {
  const auto ring = outline(mv.scene.polygons[p]);
  std::vector<Segment> open;
  for (const auto& [e, n] : edge_use) {
    if (n != 1) continue;
    const Segment s{mv.m.positions[std::size_t(e.first)], mv.m.positions[std::size_t(e.second)]};
    bool along = false;
    for (const Segment& r : ring) along |= on_segment(r, s[0]) && on_segment(r, s[1]);
    for (const Segment& r : mv.contacts) along |= on_segment(r, s[0]) && on_segment(r, s[1]);
    if (!along) open.push_back(s);
  }
  const auto same = [](const Segment& a, const Segment& b) {
    return (distance(a[0], b[0]) <= kTol && distance(a[1], b[1]) <= kTol) ||
           (distance(a[0], b[1]) <= kTol && distance(a[1], b[0]) <= kTol);
  };
  for (std::size_t i = 0; i < open.size(); ++i) {
    const Segment& s = open[i];
    bool twin = false;
    for (std::size_t j = 0; j < open.size() && !twin; ++j) twin = j != i && same(s, open[j]);
    if (twin && (contact_corner(mv, s[0]) || contact_corner(mv, s[1])))
      ++f.corner_fan_edges;
    else if (++f.cracks <= 3)
      where << " crack " << s[0] << " - " << s[1] << " in polygon " << p << ";";
  }
}

Shading measure(const Mesh& m, const Scene& scene) {
  Shading f;
  const MeshView mv(m, scene);
  std::ostringstream where;
  check_outline_joins(mv, f, where);
  const std::vector<EdgeUse> edge_use = edge_uses(m, mv.polygon_count());
  for (std::size_t p = 0; p < mv.polygon_count(); ++p) {
    count_stray_splits(mv, p, f, where);
    count_cracks(mv, p, edge_use[p], f, where);
  }
  f.where += where.str();
  return f;
}

std::string describe(const Shading& f) {
  std::ostringstream os;
  os << std::setprecision(3) << f.t_vertices << " T-vertices, " << f.cracks << " cracks (and " << f.corner_fan_edges
     << " edges of contact corners' per-triangle copies), " << f.stray_splits
     << " splits off the contact lines, worst jump across coplanar seams " << f.worst_jump << " of the floor's peak ("
     << f.seam_positions << " seam positions)" << f.where;
  return os.str();
}

// ---------------------------------------------------------------------------
// Deliberately broken copies of a mesh, to show that the checks catch what
// they are for (the uniform mesher is conforming too and has no copies, so
// it passes them: there is no artifact of this kind for it to show).

/// A vertex of tile 1 on its seam with tile 0 (x = 0.3), off the contact
/// lines and the seam's ends, and a neighbour of it along the seam.
std::pair<int, int> seam_vertex(const Mesh& m, const Scene& scene) {
  const auto contacts = contact_lines(scene);
  for (std::size_t t = 0; t < m.triangle_count(); ++t) {
    if (m.triangle_polygon[t] != 1) continue;
    for (int k = 0; k < 3; ++k) {
      const int a = m.triangles[t][std::size_t(k)], b = m.triangles[t][std::size_t((k + 1) % 3)];
      const Vec3 &pa = m.positions[std::size_t(a)], &pb = m.positions[std::size_t(b)];
      const bool seam = std::abs(pa.x - 0.3) < kTol && std::abs(pb.x - 0.3) < kTol;
      if (seam && std::abs(pa.z) < 1.9 && pa.z < 0.1 && !on_any(contacts, pa) && m.radiosity[std::size_t(a)].r > 0.3f)
        return {a, b};
    }
  }
  return {-1, -1};
}

/// Collapses vertex a of polygon 1 into b: tile 0 keeps a vertex where tile 1 has none.
Mesh with_t_vertex(Mesh m, int a, int b) {
  std::vector<std::array<int, 3>> tris;
  std::vector<int> poly;
  for (std::size_t t = 0; t < m.triangle_count(); ++t) {
    auto f = m.triangles[t];
    for (int& v : f) v = v == a ? b : v;
    if (f[0] == f[1] || f[1] == f[2] || f[2] == f[0]) continue;
    tris.push_back(f);
    poly.push_back(m.triangle_polygon[t]);
  }
  m.triangles = std::move(tris);
  m.triangle_polygon = std::move(poly);
  return m;
}

/// Splits an interior vertex of tile 0 (off the contact lines) into two
/// copies, one for half of its triangles, with values 5 % of the peak apart.
Mesh with_stray_split(Mesh m, const Scene& scene) {
  const auto contacts = contact_lines(scene);
  for (std::size_t v = 0; v < m.vertex_count(); ++v) {
    const Vec3& x = m.positions[v];
    if (m.vertex_polygon[v] != 0 || x.x < -1.5 || x.x > 0.1 || std::abs(x.z) > 1.5 || on_any(contacts, x)) continue;
    std::vector<std::size_t> star;
    for (std::size_t t = 0; t < m.triangle_count(); ++t)
      for (int k : m.triangles[t])
        if (k == int(v)) star.push_back(t);
    if (star.size() < 4) continue;
    const int copy = int(m.vertex_count());
    m.positions.push_back(x);
    m.vertex_polygon.push_back(0);
    m.radiosity.push_back(m.radiosity[v] * 1.05f);
    for (std::size_t i = 0; i < star.size() / 2; ++i)
      for (int& k : m.triangles[star[i]])
        if (k == int(v)) k = copy;
    return m;
  }
  return m;
}

struct Runs {
  Scene scene;
  Mesh direct, full, uniform, uniform_full;
  std::size_t disc_vertices = 0, uniform_vertices = 0;
};

const Runs& runs() {
  static const Runs r = [] {
    Runs r;
    const std::string obj = scene_path("tiled_floor");
    r.scene = load_obj(obj);
    test::TempDir dir;
    r.direct = penumbra_mesh(obj, "--bounces 0 --max-edge 0.25", dir, "direct");
    r.full = penumbra_mesh(obj, "--max-edge 0.25", dir, "full");
    for (int t : kTiles) r.disc_vertices += vertices_on(r.direct, t);
    std::size_t target = r.disc_vertices;
    double h = 0.25 * std::sqrt(1600.0 / double(target));
    for (int attempt = 0; attempt < 4; ++attempt) {  // match the tiles' vertices (within 5 %)
      char opt[48];
      std::snprintf(opt, sizeof opt, " --max-edge %.9g", h);
      r.uniform = penumbra_mesh(obj, std::string("--mesh uniform --bounces 0") + opt, dir, "uniform");
      r.uniform_vertices = 0;
      for (int t : kTiles) r.uniform_vertices += vertices_on(r.uniform, t);
      if (std::abs(double(r.uniform_vertices) - double(target)) <= 0.05 * double(target)) break;
      h *= std::sqrt(double(r.uniform_vertices) / double(target));
    }
    char opt[48];
    std::snprintf(opt, sizeof opt, " --max-edge %.9g", h);
    r.uniform_full = penumbra_mesh(obj, std::string("--mesh uniform") + opt, dir, "uniform_full");
    return r;
  }();
  return r;
}

TEST(ArtifactShadingDiscontinuities, NoTVerticesCracksOrSplitsOffContactLines) {
  const Runs& r = runs();
  const Shading d = measure(r.direct, r.scene), u = measure(r.uniform, r.scene);
  figure("D discontinuity (" + std::to_string(r.disc_vertices) + " tile vertices): " + describe(d));
  figure("D uniform (" + std::to_string(r.uniform_vertices) + " tile vertices): " + describe(u));
  EXPECT_EQ(d.t_vertices, 0u) << d.where;
  EXPECT_EQ(d.cracks, 0u) << d.where;
  EXPECT_GT(d.corner_fan_edges, 0u) << "the box's footprint corners have a copy per triangle outside";
  EXPECT_EQ(d.stray_splits, 0u) << d.where;
  EXPECT_GT(d.seam_positions, 20u);
  EXPECT_EQ(u.bad(), 0u) << "the uniform mesher is conforming: " << u.where;
  EXPECT_NEAR(double(r.uniform_vertices), double(r.disc_vertices), 0.1 * double(r.disc_vertices));

  // The checks catch a T-vertex, a split and a jump when there is one.
  const auto [a, b] = seam_vertex(r.direct, r.scene);
  ASSERT_GE(a, 0);
  const Shading t = measure(with_t_vertex(r.direct, a, b), r.scene);
  EXPECT_GE(t.t_vertices, 1u) << "a vertex collapsed on one side of a seam is a T-vertex";
  const Shading s = measure(with_stray_split(r.direct, r.scene), r.scene);
  EXPECT_EQ(s.stray_splits, 1u);
  EXPECT_GE(s.cracks, 2u) << "a split off the contact lines opens a crack";
  Mesh bumped = r.direct;
  bumped.radiosity[std::size_t(a)] *= 1.05f;
  EXPECT_GT(measure(bumped, r.scene).worst_jump, 0.01) << "5 % more on one copy of a seam vertex is a jump";
  figure("D controls: collapsed seam vertex -> " + describe(t) + "; split vertex -> " + describe(s));
}

TEST(ArtifactShadingDiscontinuities, NoJumpAcrossCoplanarSeamsInDirectLight) {
  // Direct light is evaluated at each vertex copy alone, so the copies on a
  // seam agree to float rounding: within 1e-5 of the floor's peak.
  const Runs& r = runs();
  const Shading d = measure(r.direct, r.scene);
  EXPECT_LE(d.worst_jump, 1e-5) << d.where;
  EXPECT_GT(d.seam_positions, 20u);
}

TEST(ArtifactShadingDiscontinuities, NoJumpAcrossCoplanarSeamsWithInterreflection) {
  // The full solve (default bounces and solver): the same within 0.1 % of
  // the peak. Each copy of a seam vertex gathers its indirect light through
  // its own polygon's elements; before the solvers averaged the copies'
  // estimates (radiosity/seams.h) the jump was 2.7 % with the hierarchical
  // solver (0.140 against 0.172 W/m^2 at (0.5815, 0, 0.2), between tiles 1
  // and 2 beside the box; uniform 4.8 %) and 0.50 % with shooting.
  const Runs& r = runs();
  const Shading d = measure(r.full, r.scene), u = measure(r.uniform_full, r.scene);
  figure("D full solve, discontinuity: " + describe(d));
  figure("D full solve, uniform: " + describe(u));
  EXPECT_EQ(d.bad(), 0u) << d.where;
  EXPECT_LE(d.worst_jump, 1e-3) << d.where;
}

}  // namespace
}  // namespace penumbra
