#include "meshing/conforming.h"

#include <algorithm>
#include <cmath>
#include <set>

#include "scene/scene.h"

namespace penumbra {
namespace {

/// Lexicographic order on points: the canonical direction of a segment, so
/// two polygons that walk a shared edge in opposite directions subdivide it
/// with the same arithmetic and get bitwise-identical points.
bool lex_less(const Vec3& a, const Vec3& b) {
  if (a.x != b.x) return a.x < b.x;
  if (a.y != b.y) return a.y < b.y;
  return a.z < b.z;
}

/// Appends the points strictly between a and b that cut [a, b] into pieces of
/// at most max_edge, in the order from a to b.
void split_evenly(const Vec3& a, const Vec3& b, double max_edge, std::vector<Vec3>& out) {
  const double len = distance(a, b);
  const auto n = max_edge > 0 ? std::size_t(std::ceil(len / max_edge)) : 1;
  if (n <= 1) return;
  const bool forward = lex_less(a, b);
  const Vec3& lo = forward ? a : b;
  const Vec3& hi = forward ? b : a;
  const std::size_t first = out.size();
  for (std::size_t k = 1; k < n; ++k) out.push_back(lerp(lo, hi, double(k) / double(n)));
  if (!forward) std::reverse(out.begin() + std::ptrdiff_t(first), out.end());
}

}  // namespace

ConformingBoundary::ConformingBoundary(const Scene& scene, double tolerance) : tol_(tolerance) {
  origin_ = scene.bounds.lo;
  // Cells about the size of a typical edge keep both the weld look-up and
  // the edge walk short; the count of cells per edge is what bounds the cost.
  std::size_t n_vertices = 0;
  for (const auto& p : scene.polygons) n_vertices += p.vertices.size();
  cell_ = std::max(scene.size() / std::max(1.0, std::cbrt(double(n_vertices))), 4 * tol_);

  corners_.resize(scene.polygons.size());
  polygon_edges_.resize(scene.polygons.size());
  for (std::size_t p = 0; p < scene.polygons.size(); ++p)
    for (const Vec3& v : scene.polygons[p].vertices) corners_[p].push_back(weld(v));
  for (std::size_t p = 0; p < corners_.size(); ++p) {
    const auto& c = corners_[p];
    for (std::size_t i = 0; i < c.size(); ++i) {
      polygon_edges_[p].push_back(edges_.size());
      edges_.push_back({int(p), c[i], c[(i + 1) % c.size()], {}});
      index_edge(edges_.size() - 1);
    }
  }
  // T-junctions: every corner of every polygon that lies inside another's edge.
  for (const auto& c : corners_)
    for (const Vec3& v : c) add_point(v);
}

ConformingBoundary::CellKey ConformingBoundary::cell_of(const Vec3& p) const {
  const auto q = [&](double v) { return std::uint64_t(std::int64_t(std::floor(v / cell_)) & 0x1fffff); };
  const Vec3 d = p - origin_;
  return q(d.x) | (q(d.y) << 21) | (q(d.z) << 42);
}

Vec3 ConformingBoundary::weld(const Vec3& p) {
  // Look in the 27 cells around p for an earlier point within tolerance.
  const Vec3 d = p - origin_;
  for (int dx = -1; dx <= 1; ++dx)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dz = -1; dz <= 1; ++dz) {
        const Vec3 q = origin_ + Vec3{d.x + dx * cell_, d.y + dy * cell_, d.z + dz * cell_};
        auto it = weld_cells_.find(cell_of(q));
        if (it == weld_cells_.end()) continue;
        for (const Vec3& w : it->second)
          if (distance(w, p) <= tol_) return w;
      }
  weld_cells_[cell_of(p)].push_back(p);
  return p;
}

void ConformingBoundary::index_edge(std::size_t e) {
  // Register the edge in every cell its tolerance-padded bounding box touches.
  const Edge& edge = edges_[e];
  const Vec3 lo = min(edge.a, edge.b) - Vec3{tol_, tol_, tol_} - origin_;
  const Vec3 hi = max(edge.a, edge.b) + Vec3{tol_, tol_, tol_} - origin_;
  const auto i0 = [&](double v) { return std::int64_t(std::floor(v / cell_)); };
  for (auto x = i0(lo.x); x <= i0(hi.x); ++x)
    for (auto y = i0(lo.y); y <= i0(hi.y); ++y)
      for (auto z = i0(lo.z); z <= i0(hi.z); ++z) {
        const Vec3 c = origin_ + Vec3{(double(x) + 0.5) * cell_, (double(y) + 0.5) * cell_,
                                      (double(z) + 0.5) * cell_};
        // Skip cells the segment cannot reach (the box of a diagonal edge is mostly empty).
        if (segment_distance(edge.a, edge.b, c) > cell_ * 0.8660254037844387 + tol_) continue;
        edge_cells_[cell_of(c)].push_back(e);
      }
}

bool ConformingBoundary::on_edge(const Edge& e, const Vec3& x) const {
  if (distance(x, e.a) <= tol_ || distance(x, e.b) <= tol_) return false;  // an end, not inside
  return segment_distance(e.a, e.b, x) <= tol_;
}

std::vector<int> ConformingBoundary::add_point(const Vec3& x) {
  std::vector<int> touched;
  auto it = edge_cells_.find(cell_of(x));
  if (it == edge_cells_.end()) return touched;
  for (std::size_t e : it->second) {
    Edge& edge = edges_[e];
    if (!on_edge(edge, x)) continue;
    const bool known = std::any_of(edge.points.begin(), edge.points.end(),
                                   [&](const Vec3& q) { return distance(q, x) <= tol_; });
    if (known) continue;
    edge.points.push_back(x);
    ++added_points_;
    touched.push_back(edge.polygon);
  }
  std::sort(touched.begin(), touched.end());
  touched.erase(std::unique(touched.begin(), touched.end()), touched.end());
  return touched;
}

namespace {

std::vector<Vec3> sorted_stops(const Vec3& a, const Vec3& b, std::vector<Vec3> stops) {
  const Vec3 dir = b - a;
  std::sort(stops.begin(), stops.end(),
            [&](const Vec3& p, const Vec3& q) { return dot(p - a, dir) < dot(q - a, dir); });
  stops.insert(stops.begin(), a);
  stops.push_back(b);
  return stops;
}

}  // namespace

void ConformingBoundary::subdivide(double max_edge) {
  for (Edge& edge : edges_) {
    const std::vector<Vec3> stops = sorted_stops(edge.a, edge.b, edge.points);
    for (std::size_t k = 0; k + 1 < stops.size(); ++k)
      split_evenly(stops[k], stops[k + 1], max_edge, edge.points);
  }
}

std::vector<Vec3> ConformingBoundary::boundary(int polygon) const {
  std::vector<Vec3> loop;
  for (std::size_t e : polygon_edges_[std::size_t(polygon)]) {
    const Edge& edge = edges_[e];
    std::vector<Vec3> stops = sorted_stops(edge.a, edge.b, edge.points);
    loop.insert(loop.end(), stops.begin(), stops.end() - 1);  // the end starts the next edge
  }
  return loop;
}

}  // namespace penumbra
