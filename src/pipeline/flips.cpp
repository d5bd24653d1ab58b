// Data-dependent triangulation of the lit receivers (Dyn, Levin & Rippa 1990,
// "Data dependent triangulations for piecewise linear interpolation"): with
// the vertices fixed, interior edges are swapped where that lowers the jump
// in the normal derivative of the interpolated direct light (their JND
// criterion, summed over the quad's five edges), by Lawson's local
// optimisation. Elements come to run along the penumbra, where the light
// changes slowly, and across it where it changes fast: the anisotropy a
// Delaunay triangulation of the same points cannot give. Traced shadow
// boundaries and polygon borders are never swapped.
#include "pipeline/mesh_stage.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <unordered_map>

#include <tbb/parallel_for.h>

#include "geometry/box_tree.h"
#include "geometry/polygon.h"
#include "util/random.h"

namespace penumbra {
namespace {

using Edge = std::pair<int, int>;
Edge key(int a, int b) { return {std::min(a, b), std::max(a, b)}; }

struct EdgeHash {
  std::size_t operator()(const Edge& e) const { return std::size_t(hash_ids(std::uint64_t(e.first), std::uint64_t(e.second))); }
};

/// An edge's triangles on either side (-1: none), whether it may turn, and
/// whether its quad or the triangles around it changed since it was last
/// tried (a try reads those six triangles only, so a clean edge would be
/// refused again).
struct Sides {
  std::array<int, 2> tris;
  bool locked = false;
  bool dirty = true;
};
using EdgeTable = std::unordered_map<Edge, Sides, EdgeHash>;

/// The triangles on each side of every edge of the triangles `tris`.
EdgeTable edge_triangles(const Mesh& m, const std::vector<int>& tris) {
  EdgeTable out;
  out.reserve(tris.size() * 2);
  for (const int t : tris)
    for (std::size_t k = 0; k < 3; ++k) {
      const auto& f = m.triangles[std::size_t(t)];
      auto [it, fresh] = out.try_emplace(key(f[k], f[(k + 1) % 3]), Sides{{t, -1}});
      if (!fresh) it->second.tris[1] = t;
    }
  return out;
}

/// Every vertex in its polygon's plane.
std::vector<Vec2> local_coordinates(const Mesh& m, const std::vector<Frame>& frames) {
  std::vector<Vec2> out(m.vertex_count());
  for (std::size_t v = 0; v < out.size(); ++v) out[v] = frames[std::size_t(m.vertex_polygon[v])].to_local(m.positions[v]);
  return out;
}

struct Flipper {
  Mesh& m;
  const std::vector<double>& f;  // the light at each vertex
  const std::vector<Vec2>& local;  // the vertices in their polygons' planes
  EdgeTable sides;

  const Vec2& at(int v) const { return local[std::size_t(v)]; }

  /// The gradient of the linear interpolant on triangle (a, b, c); false when degenerate.
  bool gradient(int a, int b, int c, Vec2& g) const {
    const Vec2 pa = at(a), e1 = at(b) - pa, e2 = at(c) - pa;
    const double det = e1.x * e2.y - e1.y * e2.x;
    if (!(std::abs(det) > 0)) return false;
    const double d1 = f[std::size_t(b)] - f[std::size_t(a)], d2 = f[std::size_t(c)] - f[std::size_t(a)];
    g = {(d1 * e2.y - d2 * e1.y) / det, (d2 * e1.x - d1 * e2.x) / det};
    return true;
  }

  /// JND of edge (a, b) between triangles with third vertices c and d:
  /// |(grad1 - grad2) . normal| x length.
  double jnd(int a, int b, int c, int d) const {
    Vec2 g1, g2;
    if (!gradient(a, b, c, g1) || !gradient(a, b, d, g2)) return HUGE_VAL;
    const Vec2 e = at(b) - at(a);
    const Vec2 n{-e.y, e.x};  // |n| = |e|: the length is in it
    return std::abs((g1.x - g2.x) * n.x + (g1.y - g2.y) * n.y);
  }

  int third(int t, int a, int b) const {
    for (int v : m.triangles[std::size_t(t)])
      if (v != a && v != b) return v;
    return -1;
  }

  /// The cost of an edge of the quad (a, b, c, d) as it would be: its
  /// neighbour across it is outside the quad, its other side is `inside`.
  double outer(int a, int b, int inside, int quad_t0, int quad_t1) const {
    const auto it = sides.find(key(a, b));
    if (it == sides.end()) return 0;
    const auto& t = it->second.tris;
    const int other = t[0] == quad_t0 || t[0] == quad_t1 ? t[1] : t[0];
    if (other < 0) return 0;  // a border: nothing to jump to
    return jnd(a, b, inside, third(other, a, b));
  }

  bool try_flip(const Edge& e);

  /// Marks the edges whose try reads triangle t: its own and its neighbours'.
  void touch(int t) {
    const auto& f = m.triangles[std::size_t(t)];
    for (int k = 0; k < 3; ++k) {
      Sides& side = sides.at(key(f[std::size_t(k)], f[std::size_t((k + 1) % 3)]));
      side.dirty = true;
      const int across = side.tris[0] == t ? side.tris[1] : side.tris[0];
      if (across < 0) continue;
      const auto& g = m.triangles[std::size_t(across)];
      for (int j = 0; j < 3; ++j) sides.at(key(g[std::size_t(j)], g[std::size_t((j + 1) % 3)])).dirty = true;
    }
  }
};

/// Whether (p, q) separates r and s strictly (the quad r, p, s, q is convex
/// at the new diagonal) with both new triangles well shaped.
bool flippable(const Vec2& p, const Vec2& q, const Vec2& r, const Vec2& s) {
  const auto cross2 = [](const Vec2& a, const Vec2& b, const Vec2& c) {
    return (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
  };
  // r s must cross p q, and the new triangles (r, s, p), (s, r, q) keep an
  // angle of 1e-3 rad (about 0.06 degrees) at least: no slivers.
  const double a1 = cross2(r, s, p), a2 = cross2(r, s, q), b1 = cross2(p, q, r), b2 = cross2(p, q, s);
  if (!((a1 > 0) != (a2 > 0) && (b1 > 0) != (b2 > 0))) return false;
  const double rs = length(s - r);
  return std::abs(a1) > 1e-3 * rs * std::max(length(p - r), length(p - s)) &&
         std::abs(a2) > 1e-3 * rs * std::max(length(q - r), length(q - s));
}

bool Flipper::try_flip(const Edge& e) {
  const auto it = sides.find(e);
  if (it == sides.end() || it->second.tris[1] < 0 || it->second.locked || !it->second.dirty) return false;
  it->second.dirty = false;
  const int t0 = it->second.tris[0], t1 = it->second.tris[1];
  if (m.triangle_polygon[std::size_t(t0)] != m.triangle_polygon[std::size_t(t1)]) return false;
  const int p = e.first, q = e.second, r = third(t0, p, q), s = third(t1, p, q);
  if (r < 0 || s < 0 || r == s || sides.count(key(r, s)) || !flippable(at(p), at(q), at(r), at(s))) return false;
  const double before = jnd(p, q, r, s) + outer(p, r, q, t0, t1) + outer(r, q, p, t0, t1) + outer(q, s, p, t0, t1) +
                        outer(s, p, q, t0, t1);
  const double after = jnd(r, s, p, q) + outer(p, r, s, t0, t1) + outer(r, q, s, t0, t1) + outer(q, s, r, t0, t1) +
                       outer(s, p, r, t0, t1);
  if (!(after < (1 - 1e-9) * before)) return false;
  // Keep each triangle counter-clockwise about its polygon's normal: the new
  // ones take the orientation of the old (r on t0's side).
  const auto& old0 = m.triangles[std::size_t(t0)];
  const bool pq_in_order = (old0[0] == p && old0[1] == q) || (old0[1] == p && old0[2] == q) || (old0[2] == p && old0[0] == q);
  const int a = pq_in_order ? p : q, b = pq_in_order ? q : p;  // t0 = (a, b, r) counter-clockwise
  m.triangles[std::size_t(t0)] = {a, s, r};
  m.triangles[std::size_t(t1)] = {b, r, s};
  sides.erase(it);
  sides[key(r, s)] = Sides{{t0, t1}};
  for (auto [u, v, from, to] : {std::array<int, 4>{a, s, t1, t0}, std::array<int, 4>{b, r, t0, t1}}) {
    auto& side = sides[key(u, v)].tris;
    for (int& t : side)
      if (t == from) t = to;
  }
  touch(t0);
  touch(t1);
  return true;
}

/// Locks every edge lying on a constraint of the polygon (in `tree`): both
/// ends within `tol` of one segment.
void lock_constrained(Flipper& fl, const SegmentTree& tree, double tol) {
  for (auto& [e, side] : fl.sides)
    if (side.tris[1] >= 0)  // a border never turns anyway
      side.locked = tree.holds(fl.m.positions[std::size_t(e.first)], fl.m.positions[std::size_t(e.second)], tol);
}

/// Lawson's sweeps over one polygon's triangles; each lowers the total, so
/// they end. Every sweep walks all edges in order, but tries only those
/// whose six triangles changed since their last try (Sides::dirty): the same
/// swaps as trying them all, at the cost of the first sweep and the swaps'
/// neighbourhoods after it (a 1,000-box room: 2.5 -> 1.1 s). Returns the
/// swaps made.
std::size_t swap_polygon(Flipper& fl) {
  std::size_t flips = 0;
  for (int pass = 0; pass < 16; ++pass) {
    std::vector<Edge> edges;  // in order of their ends: the result depends on the mesh alone
    edges.reserve(fl.sides.size());
    for (const auto& [e, side] : fl.sides)
      if (side.tris[1] >= 0 && !side.locked) edges.push_back(e);
    std::sort(edges.begin(), edges.end());
    std::size_t now = 0;
    for (const Edge& e : edges) now += fl.try_flip(e);
    flips += now;
    if (now == 0) break;
  }
  return flips;
}

}  // namespace

std::size_t swap_edges_for_light(Mesh& mesh, const std::vector<double>& light, const std::vector<Frame>& frames,
                                 const std::vector<std::vector<KindedSegment>>& constraints, double tol) {
  const std::vector<Vec2> local = local_coordinates(mesh, frames);
  std::vector<std::vector<int>> tris(frames.size());
  for (std::size_t t = 0; t < mesh.triangle_count(); ++t) tris[std::size_t(mesh.triangle_polygon[t])].push_back(int(t));
  // Polygons share no vertex (each has its own copies), so no edge and no
  // swap crosses from one to another: they are swapped in parallel, each
  // exactly as in one pass over the whole mesh.
  std::vector<std::size_t> flips(tris.size());
  tbb::parallel_for(std::size_t(0), tris.size(), [&](std::size_t p) {
    if (tris[p].empty()) return;
    Flipper fl{mesh, light, local, edge_triangles(mesh, tris[p])};
    std::vector<std::array<Vec3, 2>> ends;
    if (p < constraints.size())
      for (const KindedSegment& s : constraints[p]) ends.push_back({s.a, s.b});
    lock_constrained(fl, SegmentTree(std::move(ends)), tol);
    flips[p] = swap_polygon(fl);
  });
  return std::accumulate(flips.begin(), flips.end(), std::size_t(0));
}

}  // namespace penumbra
