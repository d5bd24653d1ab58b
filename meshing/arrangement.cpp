// CGAL's 2D arrangements: exact intersections of every shadow boundary on a
// receiver, with each edge remembering which kinds of boundary made it.
#include "meshing/arrangement.h"

#include <CGAL/Arr_consolidated_curve_data_traits_2.h>
#include <CGAL/Arr_segment_traits_2.h>
#include <CGAL/Arrangement_2.h>
#include <CGAL/Exact_predicates_exact_constructions_kernel.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <iterator>
#include <map>
#include <numeric>
#include <set>
#include <unordered_map>

#include "geometry/box_tree.h"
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

/// Snaps points to earlier points (corners first) within tol: to the first
/// one inserted, found through a grid of cells tol wide (the points within
/// tol lie in the 3 x 3 cells around; a scan of every earlier point made a
/// floor under 50,000 box polygons, with some 10^5 trace ends, take 80 s).
class Welder {
 public:
  explicit Welder(double tol) : tol_(tol), cell_(tol > 0 ? tol : 1) {}
  Vec2 operator()(const Vec2& p) {
    const std::int64_t cx = coordinate(p.x), cy = coordinate(p.y);
    std::size_t first = points_.size();
    for (std::int64_t dx = -1; dx <= 1; ++dx)
      for (std::int64_t dy = -1; dy <= 1; ++dy) {
        const auto it = cells_.find(key(cx + dx, cy + dy));
        if (it == cells_.end()) continue;
        for (std::size_t i : it->second)
          if (i < first && length(p - points_[i]) <= tol_) first = i;
      }
    if (first < points_.size()) return points_[first];
    cells_[key(cx, cy)].push_back(points_.size());
    points_.push_back(p);
    return p;
  }

 private:
  std::int64_t coordinate(double v) const {
    // Clamped far inside int64's range: neighbours' keys never overflow.
    return std::int64_t(std::clamp(std::floor(v / cell_), -4e18, 4e18));
  }
  /// Cells that share a key share a list; the distance test keeps them apart.
  static std::uint64_t key(std::int64_t x, std::int64_t y) {
    return std::uint64_t(x) * 0x9E3779B97F4A7C15ull ^ std::uint64_t(y);
  }
  double tol_, cell_;
  std::vector<Vec2> points_;
  std::unordered_map<std::uint64_t, std::vector<std::size_t>> cells_;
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

// ---- One line computed twice --------------------------------------------------
//
// Traces that lie along one line within tol and overlap are one shadow
// boundary computed twice with different rounding: collinear edges of two
// occluders, two lights sharing an edge, a trace running along the
// receiver's own edge. Kept apart, two such segments an ulp or two apart are
// distinct lines to the exact arrangement; as constraints each encroaches
// on the other all along its length, and the Delaunay refinement splits
// both until it runs out of its vertex budget, leaving triangles whose
// corners round onto one line (zero area in double). Each such group
// becomes the union of its members along one line, split where the
// strongest kind covering it changes; parts along the receiver's boundary
// are dropped (the boundary is an edge already).

struct LineItem {
  Vec2 a, b;
  int kind = kBoundary;  // kBoundary for the receiver's own edges
};

std::size_t find_root(std::vector<std::size_t>& parent, std::size_t i) {
  while (parent[i] != i) i = parent[i] = parent[parent[i]];
  return i;
}

double line_distance(const Vec2& a, const Vec2& b, const Vec2& p) {
  const Vec2 d = b - a;
  const double len = length(d);
  return len > 0 ? std::abs(cross(d, p - a)) / len : length(p - a);
}

/// Both segments lie on each other's line within tol, and overlap or touch.
bool same_line(const LineItem& s, const LineItem& t, double tol) {
  if (std::max(line_distance(s.a, s.b, t.a), line_distance(s.a, s.b, t.b)) > tol) return false;
  if (std::max(line_distance(t.a, t.b, s.a), line_distance(t.a, t.b, s.b)) > tol) return false;
  const Vec2 d = s.b - s.a;
  const double len = length(d);
  if (!(len > 0)) return false;
  const double ta = dot(t.a - s.a, d) / len, tb = dot(t.b - s.a, d) / len;
  return std::max(ta, tb) >= -tol && std::min(ta, tb) <= len + tol;
}

/// One group: the union of its members along the longest one's line; each
/// stretch gets the strongest kind among the members covering it.
void merge_group(const std::vector<LineItem>& items, const std::vector<std::size_t>& group, double tol,
                 std::vector<LabeledSegment2>& out) {
  std::size_t longest = group[0];
  for (std::size_t i : group)
    if (length(items[i].b - items[i].a) > length(items[longest].b - items[longest].a)) longest = i;
  const Vec2 o = items[longest].a;
  const Vec2 d = (items[longest].b - o) * (1.0 / length(items[longest].b - o));
  struct Span {
    double t0, t1;
    int kind;
  };
  std::vector<Span> spans;
  std::vector<double> cuts;
  for (std::size_t i : group) {
    double t0 = dot(items[i].a - o, d), t1 = dot(items[i].b - o, d);
    if (t0 > t1) std::swap(t0, t1);
    spans.push_back({t0, t1, items[i].kind});
    cuts.push_back(t0);
    cuts.push_back(t1);
  }
  // Cuts closer than tol are one point (the first of them), and every span
  // end moves to its cut, so the stretches between cuts are either wholly
  // covered by a span or not at all.
  std::sort(cuts.begin(), cuts.end());
  std::vector<double> kept;
  for (double c : cuts)
    if (kept.empty() || c - kept.back() > tol) kept.push_back(c);
  const auto snap = [&](double t) {
    // The representative of t's cluster: the last kept cut at or below it.
    return *std::prev(std::upper_bound(kept.begin(), kept.end(), t));
  };
  for (Span& s : spans) s.t0 = snap(s.t0), s.t1 = snap(s.t1);
  int run_kind = -1;
  double run_start = 0;
  const auto flush = [&](double end) {
    if (run_kind >= 0 && run_kind != kBoundary)
      out.push_back({o + d * run_start, o + d * end, std::uint8_t(run_kind)});
    run_kind = -1;
  };
  for (std::size_t k = 0; k + 1 < kept.size(); ++k) {
    // -1: a gap; kBoundary: along the receiver's edge (dropped); else the strongest kind.
    int kind = -1;
    bool on_boundary = false;
    for (const Span& s : spans) {
      if (!(s.t0 <= kept[k] && s.t1 >= kept[k + 1])) continue;
      on_boundary = on_boundary || s.kind == kBoundary;
      kind = kind < 0 ? s.kind : std::min(kind, s.kind);
    }
    if (on_boundary) kind = kBoundary;
    if (kind != run_kind) {
      flush(kept[k]);
      run_kind = kind;
      run_start = kept[k];
    }
  }
  if (!kept.empty()) flush(kept.back());
}

/// Replaces every group of traces lying along one line (with each other or
/// with a boundary edge) by its union (see above); other traces pass as they are.
std::vector<LabeledSegment2> merge_collinear(std::span<const Vec2> boundary, std::span<const LabeledSegment2> traces,
                                             double tol) {
  std::vector<LineItem> items;
  for (std::size_t i = 0; i < boundary.size(); ++i) items.push_back({boundary[i], boundary[(i + 1) % boundary.size()]});
  const std::size_t first_trace = items.size();
  for (const auto& t : traces) items.push_back({t.a, t.b, t.kind});
  const std::size_t n = items.size();
  // Only pairs whose bounding boxes, grown by tol, meet can lie along one
  // line: a box tree finds them (testing every pair was quadratic in the
  // traces of a receiver, the floor of a room of boxes holding 10^5).
  std::vector<Bounds3> box(n);
  for (std::size_t i = 0; i < n; ++i) {
    box[i].extend({items[i].a.x - tol, items[i].a.y - tol, 0});
    box[i].extend({items[i].a.x + tol, items[i].a.y + tol, 0});
    box[i].extend({items[i].b.x - tol, items[i].b.y - tol, 0});
    box[i].extend({items[i].b.x + tol, items[i].b.y + tol, 0});
  }
  const BoxTree tree(box);
  std::vector<std::size_t> parent(n);
  std::iota(parent.begin(), parent.end(), 0);
  std::vector<char> grouped(n, 0);
  // The groups are the connected components, whatever order the pairs come
  // in, each rooted at its smallest index.
  for (std::size_t i = 0; i < n; ++i)
    tree.query([&](const Bounds3& b) { return b.overlaps(box[i]); },
               [&](int jj) {
                 const std::size_t j = std::size_t(jj);
                 if (j < std::max(i + 1, first_trace) || !same_line(items[i], items[j], tol)) return true;
                 const std::size_t ri = find_root(parent, i), rj = find_root(parent, j);
                 parent[std::max(ri, rj)] = std::min(ri, rj);
                 grouped[i] = grouped[j] = 1;
                 return true;
               });
  std::vector<LabeledSegment2> out;
  std::map<std::size_t, std::vector<std::size_t>> groups;  // ordered: output independent of anything but input
  for (std::size_t i = 0; i < n; ++i) {
    if (grouped[i]) {
      groups[find_root(parent, i)].push_back(i);
    } else if (i >= first_trace) {
      out.push_back(traces[i - first_trace]);
    }
  }
  for (const auto& [root, group] : groups) merge_group(items, group, tol, out);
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

/// Short edges: their target is merged into their source (iterated to a
/// fixed point through the representative map).
Collapse collapse_short_edges(const Arrangement& arr, double tol) {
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
  return collapse;
}

/// A vertex on the polygon's boundary: one of its incident edges is a
/// boundary edge.
bool on_boundary(Arrangement::Vertex_const_handle v) {
  auto he = v->incident_halfedges(), first = he;
  do {
    bool boundary_edge = false;
    strongest_kind(he, boundary_edge);
    if (boundary_edge) return true;
  } while (++he != first);
  return false;
}

}  // namespace

ReceiverArrangement build_receiver_arrangement(std::span<const Vec2> boundary,
                                               std::span<const LabeledSegment2> traces, double tol) {
  ReceiverArrangement out;
  out.input_segments = traces.size();
  const auto merged = merge_collinear(boundary, traces, tol);
  const auto welded = weld_traces(boundary, merged, tol, out.dropped_segments);
  const auto curves = make_curves(boundary, welded, out.dropped_segments);
  Arrangement arr;
  CGAL::insert(arr, curves.begin(), curves.end());
  out.vertices = arr.number_of_vertices();
  out.faces = arr.number_of_faces();

  const Collapse collapse = collapse_short_edges(arr, tol);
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
      if (!on_boundary(v)) continue;
      const Vec2 p = collapse.find(to_vec(v->point()));
      if (on_boundary_points.insert({p.x, p.y}).second) out.boundary_points.push_back(p);
    }
  }
  return out;
}

}  // namespace penumbra
