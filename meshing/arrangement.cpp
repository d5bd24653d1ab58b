// CGAL's 2D arrangements: exact intersections of every shadow boundary on a
// receiver, with each edge remembering which kinds of boundary made it.
#include "meshing/arrangement.h"

#include <CGAL/Arr_consolidated_curve_data_traits_2.h>
#include <CGAL/Arr_segment_traits_2.h>
#include <CGAL/Arrangement_2.h>
#include <CGAL/Exact_predicates_exact_constructions_kernel.h>

#include <algorithm>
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

}  // namespace

ReceiverArrangement build_receiver_arrangement(std::span<const Vec2> boundary,
                                               std::span<const LabeledSegment2> traces) {
  ReceiverArrangement out;
  out.input_segments = traces.size();
  const auto curves = make_curves(boundary, traces, out.dropped_segments);
  Arrangement arr;
  CGAL::insert(arr, curves.begin(), curves.end());
  out.vertices = arr.number_of_vertices();
  out.faces = arr.number_of_faces();

  std::set<std::pair<double, double>> on_boundary_points;
  for (auto e = arr.edges_begin(); e != arr.edges_end(); ++e) {
    bool boundary_edge = false;
    const int kind = strongest_kind(e, boundary_edge);
    if (boundary_edge) continue;  // already an edge of the polygon
    const Vec2 a = to_vec(e->source()->point()), b = to_vec(e->target()->point());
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
          const Vec2 p = to_vec(v->point());
          if (on_boundary_points.insert({p.x, p.y}).second) out.boundary_points.push_back(p);
          break;
        }
      } while (++he != first);
    }
  }
  return out;
}

}  // namespace penumbra
