// CGAL's 2D arrangements: exact intersections of every shadow boundary on a
// receiver, with each edge remembering which kinds of boundary made it.
#include "meshing/arrangement.h"

#include <CGAL/Arr_consolidated_curve_data_traits_2.h>
#include <CGAL/Arr_segment_traits_2.h>
#include <CGAL/Arrangement_2.h>
#include <CGAL/Exact_predicates_exact_constructions_kernel.h>

#include <algorithm>
#include <map>
#include <set>

#include "geometry/polygon.h"

namespace penumbra {
namespace {

using K = CGAL::Exact_predicates_exact_constructions_kernel;
using SegTraits = CGAL::Arr_segment_traits_2<K>;
// Curve data: the kind code; overlapping curves consolidate their data sets.
using Traits = CGAL::Arr_consolidated_curve_data_traits_2<SegTraits, int>;
using Arrangement = CGAL::Arrangement_2<Traits>;
using Point = K::Point_2;

constexpr int kBoundary = 3;

Vec2 to_vec(const Point& p) { return {CGAL::to_double(p.x()), CGAL::to_double(p.y())}; }

/// Lowest kind among an edge's data (kBoundary when only the boundary made it).
template <class Handle>
int strongest_kind(const Handle& e, bool& on_boundary) {
  int best = kBoundary;
  on_boundary = false;
  for (auto it = e->curve().data().begin(); it != e->curve().data().end(); ++it) {
    if (*it == kBoundary) on_boundary = true;
    best = std::min(best, *it);
  }
  return best;
}

/// Traces as curves, zero-length and exact duplicates dropped (a degenerate
/// segment is invalid input for the arrangement).
std::vector<Traits::Curve_2> make_curves(std::span<const Vec2> boundary,
                                         std::span<const LabeledSegment2> traces,
                                         std::size_t& dropped) {
  std::vector<Traits::Curve_2> curves;
  std::set<std::array<double, 5>> seen;
  const auto add = [&](const Vec2& a, const Vec2& b, int kind) {
    if (a == b) { ++dropped; return; }
    const bool fwd = a.x < b.x || (a.x == b.x && a.y < b.y);
    const Vec2 &p = fwd ? a : b, &q = fwd ? b : a;
    if (!seen.insert({p.x, p.y, q.x, q.y, double(kind)}).second) { ++dropped; return; }
    curves.emplace_back(SegTraits::Curve_2(Point(p.x, p.y), Point(q.x, q.y)), kind);
  };
  for (std::size_t i = 0; i < boundary.size(); ++i)
    add(boundary[i], boundary[(i + 1) % boundary.size()], kBoundary);
  for (const auto& s : traces) add(s.a, s.b, s.kind);
  return curves;
}

/// Snaps points to earlier points (corners first) within tol.
class Welder {
 public:
  explicit Welder(double tol) : tol_(tol) {}
  Vec2 operator()(const Vec2& p) {
    for (const Vec2& q : points_)
      if (length(p - q) <= tol_) return q;
    points_.push_back(p);
    return p;
  }

 private:
  double tol_;
  std::vector<Vec2> points_;
};

/// Welds trace ends to each other and to corners, then lengthens every trace
/// by 2 tol at both ends. A trace computed in double that should end on the
/// polygon's edge or on another trace stops a rounding error short of it or
/// past it; lengthened, it crosses, the arrangement puts the crossing exactly
/// on both, and the stub beyond (shorter than 3 tol) is dropped afterwards.
std::vector<LabeledSegment2> weld_traces(std::span<const Vec2> boundary,
                                         std::span<const LabeledSegment2> traces, double tol,
                                         std::size_t& dropped) {
  Welder weld(tol);
  for (const Vec2& c : boundary) weld(c);
  std::vector<LabeledSegment2> out;
  for (const auto& t : traces) {
    LabeledSegment2 w{weld(t.a), weld(t.b), t.kind};
    const double len = length(w.b - w.a);
    if (len <= tol) { ++dropped; continue; }
    const Vec2 d = (w.b - w.a) * (2 * tol / len);
    out.push_back({w.a - d, w.b + d, w.kind});
  }
  return out;
}

/// Union-find representatives of arrangement vertices joined by edges shorter than tol.
struct Collapse {
  std::map<std::pair<double, double>, Vec2> rep;
  Vec2 find(const Vec2& p) const {
    auto it = rep.find({p.x, p.y});
    return it == rep.end() ? p : it->second;
  }
};

}  // namespace

ReceiverArrangement build_receiver_arrangement(std::span<const Vec2> boundary,
                                               std::span<const LabeledSegment2> traces, double tol) {
  ReceiverArrangement out;
  out.input_segments = traces.size();
  const auto welded = weld_traces(boundary, traces, tol, out.dropped_segments);
  const auto curves = make_curves(boundary, welded, out.dropped_segments);
  Arrangement arr;
  CGAL::insert(arr, curves.begin(), curves.end());
  out.vertices = arr.number_of_vertices();
  out.faces = arr.number_of_faces();

  // Short edges: their target is merged into their source (iterated to a
  // fixed point through the representative map).
  Collapse collapse;
  for (auto e = arr.edges_begin(); e != arr.edges_end(); ++e) {
    const Vec2 a = to_vec(e->source()->point()), b = to_vec(e->target()->point());
    if (length(b - a) > tol) continue;
    const Vec2 ra = collapse.find(a), rb = collapse.find(b);
    if (ra == rb) continue;
    for (auto& [k, v] : collapse.rep)
      if (v == rb) v = ra;
    collapse.rep[{rb.x, rb.y}] = ra;
    collapse.rep[{b.x, b.y}] = ra;
  }
  std::set<std::array<double, 4>> emitted;
  const auto is_stub = [&](const Arrangement::Halfedge_handle& e) {
    const double len = length(to_vec(e->target()->point()) - to_vec(e->source()->point()));
    return len <= 3 * tol && (e->source()->degree() == 1 || e->target()->degree() == 1);
  };
  std::set<std::pair<double, double>> on_boundary_points;
  for (auto e = arr.edges_begin(); e != arr.edges_end(); ++e) {
    bool boundary_edge = false;
    const int kind = strongest_kind(e, boundary_edge);
    if (boundary_edge) continue;  // already an edge of the polygon
    if (is_stub(e)) continue;     // the lengthened end past a crossing
    const Vec2 a = collapse.find(to_vec(e->source()->point()));
    const Vec2 b = collapse.find(to_vec(e->target()->point()));
    if (a == b) continue;
    const bool fwd = a.x < b.x || (a.x == b.x && a.y < b.y);
    if (!emitted.insert(fwd ? std::array{a.x, a.y, b.x, b.y} : std::array{b.x, b.y, a.x, a.y}).second) continue;
    // Traces were clipped to the receiver; rounding can leave a sliver just
    // outside. Edges whose midpoint is outside the polygon are dropped.
    if (!point_in_polygon(boundary, (a + b) * 0.5)) continue;
    out.edges.push_back({a, b, std::uint8_t(kind)});
    for (auto v : {e->source(), e->target()}) {
      // A vertex on the boundary: one of its incident edges is a boundary edge.
      auto he = v->incident_halfedges(), first = he;
      do {
        bool b_edge = false;
        strongest_kind(he, b_edge);
        if (b_edge) {
          const Vec2 p = collapse.find(to_vec(v->point()));
          if (on_boundary_points.insert({p.x, p.y}).second) out.boundary_points.push_back(p);
          break;
        }
      } while (++he != first);
    }
  }
  return out;
}

}  // namespace penumbra
