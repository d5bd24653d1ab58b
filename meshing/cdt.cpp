// CGAL's constrained Delaunay triangulation and Delaunay refinement.
#include "meshing/cdt.h"

#include <CGAL/Constrained_Delaunay_triangulation_2.h>
#include <CGAL/Constrained_triangulation_plus_2.h>
#include <CGAL/Delaunay_mesh_face_base_2.h>
#include <CGAL/Delaunay_mesh_size_criteria_2.h>
#include <CGAL/Delaunay_mesh_vertex_base_2.h>
// The levels of CGAL's Delaunay_mesher_2, in the order it includes them.
#include <CGAL/Mesh_2/Refine_edges_with_clusters.h>
#include <CGAL/Mesh_2/Refine_edges_visitor.h>
#include <CGAL/Mesh_2/Refine_faces.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>

#include <algorithm>
#include <cmath>
#include <map>

#include "util/error.h"

namespace penumbra {
namespace {

struct VertexInfo {
  int boundary = -1;  // index into the input boundary loop, -1 for other points
  int index = -1;     // index in the output (of its first copy)
  bool on_constraint = false;  // an end of a constrained edge (the boundary's included)
  bool on_d0 = false;          // an end of a D0 edge: its copies split there
};

// Constraints do not cross (the arrangement resolved every intersection), but
// rounding its exact points to double can make two nearly touching segments
// cross by an ulp: Exact_predicates_tag handles that. The _plus_ hierarchy
// remembers which input constraint every refined sub-edge belongs to.
using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Vb = CGAL::Triangulation_vertex_base_with_info_2<VertexInfo, K, CGAL::Delaunay_mesh_vertex_base_2<K>>;
using Fb = CGAL::Delaunay_mesh_face_base_2<K>;
using Tds = CGAL::Triangulation_data_structure_2<Vb, Fb>;
using CDTBase = CGAL::Constrained_Delaunay_triangulation_2<K, Tds, CGAL::Exact_predicates_tag>;
using CDT = CGAL::Constrained_triangulation_plus_2<CDTBase>;
using Criteria = CGAL::Delaunay_mesh_size_criteria_2<CDT>;
using Point = K::Point_2;
using Face = CDT::Face_handle;
using Vertex = CDT::Vertex_handle;

constexpr std::uint8_t kBoundary = 3;
constexpr double kHalfTurn = 3.14159265358979323846;
/// How far beyond a half-turn a run must reach to count as a corner's fan:
/// 10 degrees, so that a contact line bent a little (the footprint of a
/// finely faceted cylinder turns by 360 / n degrees at each vertex) keeps
/// one copy per side, as a straight line does.
constexpr double kCornerMargin = kHalfTurn / 18;

// ---- Delaunay refinement with a floor -------------------------------------------
//
// Ruppert/Chew refinement (CGAL's Delaunay_mesher_2) splits every
// constrained edge that a vertex encroaches (lies in its diametral circle),
// however short the edge gets. Two constraints closer than max_edge encroach
// on each other all along their length, so the edges are split down to
// their distance: L / d vertices. Shadow boundaries come that close wherever
// a penumbra is thin (an occluder edge just above the receiver, a sliver
// occluder, edges of neighbouring occluders nearly in line), and a polygon
// of aspect 1e4 is its own such pair; the refinement then ran into its
// vertex budget (tens of thousands of vertices per polygon). Here a
// constrained edge shorter than the floor counts as conforming: it is not
// split, and a circumcentre that would encroach on it is not inserted (its
// face is left as it is, as CGAL's Delaunay_mesher_no_edge_refinement_2 does
// for every edge). Above the floor the refinement is CGAL's, clusters of
// small input angles included.

/// Gabriel's test, with constrained edges shorter than `min_length` always conforming.
template <class Tr>
struct GabrielAboveFloor {
  using Gabriel = CGAL::Mesh_2::Is_locally_conforming_Gabriel<Tr>;
  using Vertex_handle = typename Tr::Vertex_handle;
  using Face_handle = typename Tr::Face_handle;
  using Point = typename Tr::Point;
  double min_length2 = 0;

  bool short_edge(const Vertex_handle& a, const Vertex_handle& b) const {
    return CGAL::to_double(CGAL::squared_distance(a->point(), b->point())) < min_length2;
  }
  bool operator()(const Tr& tr, const Face_handle& f, int i) const {
    return short_edge(f->vertex(tr.cw(i)), f->vertex(tr.ccw(i))) || Gabriel()(tr, f, i);
  }
  bool operator()(const Tr& tr, const Vertex_handle& a, const Vertex_handle& b) const {
    return short_edge(a, b) || Gabriel()(tr, a, b);
  }
  bool operator()(const Tr& tr, const Face_handle& f, int i, const Point& p) const {
    return short_edge(f->vertex(tr.cw(i)), f->vertex(tr.ccw(i))) || Gabriel()(tr, f, i, p);
  }
  bool operator()(const Tr& tr, const Vertex_handle& a, const Vertex_handle& b, const Point& p) const {
    return short_edge(a, b) || Gabriel()(tr, a, b, p);
  }
};

/// CGAL's edge level (with clusters) that drops the face of a refinement
/// point encroaching on a constrained edge below the floor, or landing on an
/// existing vertex or outside the domain (which would insert nothing, or
/// nothing that helps, and leave the face to be picked again).
template <class Tr>
class EdgesAboveFloor : public CGAL::Mesh_2::Refine_edges_base_with_clusters<Tr, GabrielAboveFloor<Tr>> {
  using Super = CGAL::Mesh_2::Refine_edges_base_with_clusters<Tr, GabrielAboveFloor<Tr>>;
  using Zone = typename CGAL::Triangulation_mesher_level_traits_2<Tr>::Zone;

 public:
  EdgesAboveFloor(Tr& tr, CGAL::Mesh_2::Clusters<Tr>& clusters) : Super(tr, clusters) {}
  void set_floor(double min_length) { this->is_locally_conform.min_length2 = min_length * min_length; }

  CGAL::Mesher_level_conflict_status test_point_conflict_from_superior_impl(const typename Tr::Point& p, Zone& z) {
    const GabrielAboveFloor<Tr>& c = this->is_locally_conform;
    for (const auto& [f, i] : z.boundary_edges)
      if (f->is_constrained(i) && c.short_edge(f->vertex(this->tr.cw(i)), f->vertex(this->tr.ccw(i))) &&
          !typename GabrielAboveFloor<Tr>::Gabriel()(this->tr, f, i, p))
        return CGAL::CONFLICT_AND_ELEMENT_SHOULD_BE_DROPPED;
    const CGAL::Mesher_level_conflict_status status = Super::test_point_conflict_from_superior_impl(p, z);
    if (status != CGAL::NO_CONFLICT) return status;
    if (z.locate_type == Tr::VERTEX || !z.fh->is_in_domain()) return CGAL::CONFLICT_AND_ELEMENT_SHOULD_BE_DROPPED;
    return status;
  }
};

/// Delaunay_mesher_2's levels and step-by-step driver, with the edge level above.
class FloorMesher {
  using Edges = CGAL::Mesh_2::Refine_edges_with_clusters<CDT, GabrielAboveFloor<CDT>, EdgesAboveFloor<CDT>>;
  using Faces = CGAL::Mesh_2::Refine_faces<CDT, Criteria, Edges>;

 public:
  /// The domain (Face::is_in_domain) must be marked before.
  FloorMesher(CDT& cdt, const Criteria& criteria, double min_length)
      : criteria_(criteria),
        clusters_(cdt),
        edges_(cdt, clusters_, null_level_),
        faces_(cdt, criteria_, edges_),
        visitor_(faces_, edges_, null_visitor_) {
    edges_.set_floor(min_length);
    clusters_.create_clusters();
    edges_.scan_triangulation();
    faces_.scan_triangulation();
  }
  bool done() { return faces_.is_algorithm_done(); }
  void step() { faces_.try_to_insert_one_point(visitor_); }

 private:
  Criteria criteria_;
  CGAL::Null_mesher_level null_level_;
  CGAL::Null_mesh_visitor null_visitor_;
  CGAL::Mesh_2::Clusters<CDT> clusters_;
  Edges edges_;
  Faces faces_;
  CGAL::Mesh_2::Refine_edges_visitor_from_faces<Faces> visitor_;
};

Point to_cgal(const Vec2& p) { return {p.x, p.y}; }
Vec2 from_cgal(const Point& p) { return {p.x(), p.y()}; }

/// Marks the faces inside the polygon: those that cannot be reached from the
/// infinite face without crossing a constrained edge (as CGAL's mesher does;
/// interior constraints lie inside the boundary, so they change nothing).
void mark_domain(CDT& cdt) {
  for (auto f = cdt.all_faces_begin(); f != cdt.all_faces_end(); ++f) f->set_in_domain(true);
  std::vector<Face> stack{cdt.infinite_face()};
  cdt.infinite_face()->set_in_domain(false);
  while (!stack.empty()) {
    const Face f = stack.back();
    stack.pop_back();
    for (int i = 0; i < 3; ++i) {
      const Face g = f->neighbor(i);
      if (!g->is_in_domain() || cdt.is_constrained({f, i})) continue;
      g->set_in_domain(false);
      stack.push_back(g);
    }
  }
}

bool in_domain(const CDT& cdt, Face f) { return !cdt.is_infinite(f) && f->is_in_domain(); }

class Builder {
 public:
  explicit Builder(const PolygonCdtInput& in) : in_(in) {}

  PolygonCdtOutput run() {
    make_hint_grid();
    insert_input();
    if (in_.max_edge > 0) refine();
    mark_domain(cdt_);
    if (!in_.late_points.empty()) insert_late();  // keeps the domain marked as it inserts
    mark_constrained_vertices();
    emit_vertices();
    emit_triangles();
    emit_edges();
    if (out_.triangles.empty()) throw RunError("constrained triangulation produced no triangle");
    out_.refinement_truncated = truncated_;
    return std::move(out_);
  }

 private:
  Vec3 world(Vertex v) const {
    const int b = v->info().boundary;
    // Boundary vertices keep their exact 3D position: conforming needs the
    // neighbour's copy to be bitwise equal.
    return b >= 0 ? in_.boundary[std::size_t(b)] : in_.frame.to_world({v->point().x(), v->point().y()});
  }

  /// Delaunay refinement down to a floor of max_edge / 64 (six halvings:
  /// finer input features are kept as they are, not graded down to), step
  /// by step so a runaway stops at a vertex budget instead of hanging: 64
  /// times the vertices a uniform mesh of the polygon needs, plus a floor.
  void refine() {
    const double s = std::sin(in_.min_angle_deg * 3.14159265358979323846 / 180.0);
    // No seeds: faces reachable from infinity without crossing a constraint
    // are outside; the polygon is refined.
    mark_domain(cdt_);
    FloorMesher mesher(cdt_, Criteria(s * s, in_.max_edge), in_.max_edge / 64);
    const double area = std::abs(signed_area(loop_));
    const std::size_t budget =
        std::size_t(64.0 * area / (0.43 * in_.max_edge * in_.max_edge)) + 64 * cdt_.number_of_vertices() + 10000;
    // Steps that insert nothing (a refinement point that rounds onto an
    // existing vertex near a nearly degenerate face) can cycle forever: the
    // refinement also stops after 4096 steps in a row without a new vertex.
    std::size_t stalled = 0, last = cdt_.number_of_vertices();
    while (!mesher.done()) {
      if (cdt_.number_of_vertices() > budget || stalled > 4096) {
        truncated_ = true;
        break;
      }
      mesher.step();
      const std::size_t now = cdt_.number_of_vertices();
      stalled = now == last ? stalled + 1 : 0;
      last = now;
    }
  }

  /// The late points, after the refinement, each admissible as an extra
  /// point is. One that falls within the snap tolerance of an interior
  /// constrained edge (where a midpoint of that edge lands after rounding)
  /// splits the edge at its midpoint instead: a vertex a hair beside a
  /// constraint would leave a sliver that no flip removes.
  void insert_late() {
    for (const Vec3& p : in_.late_points) {
      if (!admissible(p)) continue;
      const Vec2 q = in_.frame.to_local(p);
      CDT::Locate_type lt;
      int li = 0;
      Vertex& cell = hint_cells_[hint_cell(q)];
      const Face f = cdt_.locate(to_cgal(q), lt, li, hint(cell));
      if (lt == CDT::VERTEX || lt == CDT::OUTSIDE_CONVEX_HULL || lt == CDT::OUTSIDE_AFFINE_HULL || !f->is_in_domain())
        continue;
      const int split = near_constraint(f, q);
      if (split == -2) continue;
      last_ = cell = split >= 0 ? cdt_.insert(split_point(f, split), CDT::EDGE, f, split) : cdt_.insert(to_cgal(q), f);
      // Every face the insertion made has the new vertex as a corner (it
      // re-triangulates its conflict zone as a star), inside the domain.
      auto fc = cdt_.incident_faces(last_), done = fc;
      do if (!cdt_.is_infinite(fc)) fc->set_in_domain(true); while (++fc != done);
    }
  }

  /// The edge of f whose constraint q lies within the snap tolerance of, -1
  /// when none, -2 when q is that close to a corner of f, or the constraint
  /// is the polygon's boundary (it must not gain points: the neighbour shares
  /// them), or q is not near its middle.
  int near_constraint(Face f, const Vec2& q) const {
    for (int i = 0; i < 3; ++i)
      if (length(from_cgal(f->vertex(i)->point()) - q) <= in_.snap_tolerance) return -2;
    for (int i = 0; i < 3; ++i) {
      if (!cdt_.is_constrained({f, i})) continue;
      const Vec2 a = from_cgal(f->vertex(CDT::cw(i))->point()), b = from_cgal(f->vertex(CDT::ccw(i))->point());
      if (segment_distance(a, b, q) > in_.snap_tolerance) continue;
      const double t = dot(q - a, b - a) / dot(b - a, b - a);
      const bool boundary = !in_domain(cdt_, f) || !in_domain(cdt_, f->neighbor(i));
      return boundary || std::abs(t - 0.5) > 0.25 ? -2 : i;
    }
    return -1;
  }
  Point split_point(Face f, int i) const {
    return CGAL::midpoint(f->vertex(CDT::cw(i))->point(), f->vertex(CDT::ccw(i))->point());
  }

  /// A constraint end near a boundary point becomes that point exactly: the
  /// first in boundary order within the snap tolerance. Only ends of the
  /// boundary edges filed under the end's hint-grid cell can be that close
  /// (a scan of every boundary point per end cost 15 % of meshing a floor
  /// with thousands).
  Vec3 snap(const Vec3& p) const {
    int best = -1;
    for (const int e : edge_cells_[hint_cell(in_.frame.to_local(p))])
      for (const int i : {e, int((std::size_t(e) + 1) % loop_.size())})
        if (distance(p, in_.boundary[std::size_t(i)]) <= in_.snap_tolerance && (best < 0 || i < best)) best = i;
    return best >= 0 ? in_.boundary[std::size_t(best)] : p;
  }

  /// Each point is located by a walk from a vertex near it (its hint-grid
  /// cell's last, else the last inserted); the order of insertion, and so
  /// the triangulation, stays the input's. A walk from an arbitrary face
  /// costs O(sqrt n) per point: 60 % of the meshing time of a floor with a
  /// million vertices.
  Vertex insert_point(const Vec3& p, int boundary_index) {
    const Vec2 q = in_.frame.to_local(p);
    if (boundary_index >= 0) loop_.push_back(q);
    Vertex& cell = hint_cells_[hint_cell(q)];
    const Vertex v = cdt_.insert(to_cgal(q), hint(cell));
    last_ = cell = v;
    if (boundary_index >= 0) v->info().boundary = boundary_index;
    return v;
  }

  /// A grid of about one cell per 16 input points over the polygon's box
  /// in its plane, each cell holding the last vertex inserted in it: the
  /// walk for a point starts there, so it is short in whatever order the
  /// input comes (the adaptive passes' points follow the previous mesh's
  /// triangle order, which jumps about).
  void make_hint_grid() {
    hint_lo_ = {HUGE_VAL, HUGE_VAL};
    Vec2 hi{-HUGE_VAL, -HUGE_VAL};
    for (const Vec3& b : in_.boundary) {
      const Vec2 q = in_.frame.to_local(b);
      hint_lo_ = {std::min(hint_lo_.x, q.x), std::min(hint_lo_.y, q.y)};
      hi = {std::max(hi.x, q.x), std::max(hi.y, q.y)};
    }
    const double points = double(in_.boundary.size() + in_.interior_points.size() + 2 * in_.constraints.size());
    hint_side_ = std::clamp(int(std::sqrt(points / 16)), 1, 1024);
    const double extent = std::max(hi.x - hint_lo_.x, hi.y - hint_lo_.y);
    hint_scale_ = extent > 0 ? hint_side_ / extent : 0;
    hint_cells_.assign(std::size_t(hint_side_) * std::size_t(hint_side_), Vertex());
  }

  std::size_t hint_cell(const Vec2& q) const {
    auto index = [&](double v, double lo) {
      const double t = (v - lo) * hint_scale_;
      return std::size_t(std::clamp(std::isfinite(t) ? int(t) : 0, 0, hint_side_ - 1));
    };
    return index(q.y, hint_lo_.y) * std::size_t(hint_side_) + index(q.x, hint_lo_.x);
  }

  void insert_input() {
    std::vector<Vertex> loop;
    for (std::size_t i = 0; i < in_.boundary.size(); ++i) loop.push_back(insert_point(in_.boundary[i], int(i)));
    for (std::size_t i = 0; i < loop.size(); ++i) {
      const Vertex a = loop[i], b = loop[(i + 1) % loop.size()];
      if (a != b) kind_[cdt_.insert_constraint(a, b)] = kBoundary;
    }
    file_boundary_edges();
    for (const Vec3& p : in_.interior_points)
      if (admissible(p)) insert_point(p, -1);
    for (const KindedSegment& s : in_.constraints) {
      const Vec3 a = snap(s.a), b = snap(s.b);
      if (!is_finite(a) || !is_finite(b) || distance(a, b) <= in_.snap_tolerance) continue;
      const Vertex va = insert_point(a, -1), vb = insert_point(b, -1);
      if (va != vb) kind_[cdt_.insert_constraint(va, vb)] = s.kind;
    }
  }

  /// An extra point enters the triangulation only when it is finite and
  /// lies inside the polygon, farther than the snap tolerance from its
  /// boundary: CGAL's predicates abort on a non-finite coordinate, and a
  /// point outside (or a hair inside) would only make slivers.
  bool admissible(const Vec3& p) const {
    if (!is_finite(p)) return false;
    const Vec2 q = in_.frame.to_local(p);
    return std::isfinite(q.x) && std::isfinite(q.y) && point_in_polygon(loop_, q) && off_boundary(q);
  }

  /// Farther than the snap tolerance from every boundary edge. Only the
  /// edges filed under q's hint-grid cell can be that close (a scan of
  /// every edge per point cost 8 % of meshing the floor of a 10,000-polygon
  /// room).
  bool off_boundary(const Vec2& q) const {
    for (const int e : edge_cells_[hint_cell(q)]) {
      const std::size_t i = std::size_t(e), j = (i + 1) % loop_.size();
      if (segment_distance(loop_[i], loop_[j], q) <= in_.snap_tolerance) return false;
    }
    return true;
  }

  /// Files each boundary edge (loop_[i] to loop_[i + 1]; loop_ holds the
  /// boundary points in order) under every hint cell its box, grown by the
  /// snap tolerance, meets: whatever lies within the tolerance of the edge
  /// or of its ends finds it in its own cell.
  void file_boundary_edges() {
    edge_cells_.assign(hint_cells_.size(), {});
    const double tol = in_.snap_tolerance;
    for (std::size_t i = 0, k = loop_.size(); i < k; ++i) {
      const Vec2 &a = loop_[i], &b = loop_[(i + 1) % k];
      const std::size_t c0 = hint_cell({std::min(a.x, b.x) - tol, std::min(a.y, b.y) - tol});
      const std::size_t c1 = hint_cell({std::max(a.x, b.x) + tol, std::max(a.y, b.y) + tol});
      const std::size_t side = std::size_t(hint_side_);
      for (std::size_t y = c0 / side; y <= c1 / side; ++y)
        for (std::size_t x = c0 % side; x <= c1 % side; ++x) edge_cells_[y * side + x].push_back(int(i));
    }
  }

  /// Marks the ends of every constrained edge, and of every D0 edge, in one
  /// pass over the edges (circulating around every vertex instead cost a
  /// third of the triangulation's own time on a floor of 10^5 vertices).
  /// Each constrained edge's kind is recorded in the edges' order, which
  /// emit_edges walks again (nothing changes the triangulation between):
  /// the kind is a lookup in the constraint hierarchy, a fifth of the
  /// output's cost on a floor of 400,000 vertices when done twice.
  void mark_constrained_vertices() {
    for (auto e = cdt_.finite_edges_begin(); e != cdt_.finite_edges_end(); ++e) {
      if (!cdt_.is_constrained(*e)) continue;
      const Vertex a = e->first->vertex(CDT::cw(e->second)), b = e->first->vertex(CDT::ccw(e->second));
      a->info().on_constraint = b->info().on_constraint = true;
      kinds_.push_back(edge_kind(a, b));
      if (kinds_.back() == 0) a->info().on_d0 = b->info().on_d0 = true;
    }
  }

  /// Kind of a constrained edge: the strongest of the constraints it lies on.
  std::uint8_t edge_kind(Vertex a, Vertex b) const {
    std::uint8_t k = kBoundary;
    for (auto ctx : cdt_.contexts(a, b)) {
      const auto it = kind_.find(ctx.id());
      if (it != kind_.end()) k = std::min(k, it->second);
    }
    return k;
  }
  bool is_d0(Face f, int i) const {
    return cdt_.is_constrained({f, i}) && edge_kind(f->vertex(CDT::cw(i)), f->vertex(CDT::ccw(i))) == 0;
  }

  void emit_vertices() {
    for (auto v = cdt_.finite_vertices_begin(); v != cdt_.finite_vertices_end(); ++v) {
      v->info().index = int(out_.positions.size());
      out_.positions.push_back(world(v));
      if (v->info().boundary < 0 && !v->info().on_constraint) out_.free_vertices.push_back(out_.positions.back());
      out_.side.push_back({});
    }
  }

  /// Triangles, with one vertex copy per side of every D0 edge: the faces
  /// around a vertex are split into runs at D0 edges and at the domain's
  /// boundary; each run after the first gets its own copy.
  void emit_triangles() {
    std::map<std::pair<const void*, int>, int> corner;  // (face, local vertex) -> output index
    for (auto v = cdt_.finite_vertices_begin(); v != cdt_.finite_vertices_end(); ++v)
      if (v->info().on_d0) split_vertex(v, corner);  // elsewhere one copy serves every face
    for (auto f = cdt_.finite_faces_begin(); f != cdt_.finite_faces_end(); ++f) {
      if (!f->is_in_domain()) continue;
      std::array<int, 3> t;
      for (int k = 0; k < 3; ++k) {
        const VertexInfo& v = f->vertex(k)->info();
        const auto it = v.on_d0 ? corner.find({&*f, k}) : corner.end();  // only those split have copies
        t[std::size_t(k)] = it != corner.end() ? it->second : v.index;
      }
      out_.triangles.push_back(t);
    }
  }

  /// The faces around v in runs between D0 edges and the domain's boundary
  /// (none when no D0 edge cuts the ring between two faces of the domain).
  std::vector<std::vector<Face>> runs_around(Vertex v) const {
    std::vector<Face> ring;
    auto fc = cdt_.incident_faces(v), done = fc;
    do ring.push_back(fc); while (++fc != done);
    // Separator after ring[k]: the edge it shares with ring[k+1].
    std::vector<bool> cut(ring.size());
    std::size_t cuts = 0;
    for (std::size_t k = 0; k < ring.size(); ++k) {
      const Face f = ring[k], g = ring[(k + 1) % ring.size()];
      const int i = f->index(v);
      cut[k] = !in_domain(cdt_, f) || !in_domain(cdt_, g) || is_d0(f, CDT::ccw(i));
      cuts += cut[k] && in_domain(cdt_, f) && in_domain(cdt_, g);  // D0 cuts only
    }
    std::vector<std::vector<Face>> runs;
    if (cuts == 0) return runs;
    std::size_t start = 0;
    while (!cut[start]) ++start;
    for (std::size_t n = 1; n <= ring.size(); ++n) {
      const std::size_t k = (start + n) % ring.size();
      if (!in_domain(cdt_, ring[k])) continue;
      if (cut[(k + ring.size() - 1) % ring.size()] || runs.empty()) runs.emplace_back();
      runs.back().push_back(ring[k]);
    }
    return runs;
  }

  /// The angle of face f at its corner v.
  double angle_at(Face f, Vertex v) const {
    const int i = f->index(v);
    const Vec2 o = from_cgal(v->point()), a = from_cgal(f->vertex(CDT::ccw(i))->point()) - o,
               b = from_cgal(f->vertex(CDT::cw(i))->point()) - o;
    return std::atan2(std::abs(a.x * b.y - a.y * b.x), dot(a, b));
  }

  /// One copy of v per run of faces between D0 edges, each a hair inside its
  /// run; the first run keeps v's index. A run wider than a half-turn (the
  /// outside of a contact footprint's corner, 270 degrees, or the end of a
  /// contact line) gets a copy per face: the light there is discontinuous
  /// by direction (the shadow lines of the occluder's edge fan out from the
  /// corner, dark beside one face, lit beside the other), and one copy
  /// evaluated along the run's mean direction leaked light into the dark
  /// side's triangles (30 % of the unoccluded light 1 mm beside the corner).
  void split_vertex(Vertex v, std::map<std::pair<const void*, int>, int>& corner) {
    int current = -1;
    for (const std::vector<Face>& run : runs_around(v)) {
      double span = 0;
      for (const Face f : run) span += angle_at(f, v);
      const bool per_face = span > kHalfTurn + kCornerMargin;
      for (std::size_t k = 0; k < run.size(); ++k) {
        if (k == 0 || per_face) current = new_copy(v, current);
        corner[{&*run[k], run[k]->index(v)}] = current;
        add_side(current, run[k], v);
      }
    }
  }

  /// v's index for its first copy, a new vertex at its position after.
  int new_copy(Vertex v, int current) {
    if (current < 0) return v->info().index;
    out_.positions.push_back(out_.positions[std::size_t(v->info().index)]);
    out_.side.push_back({});
    return int(out_.positions.size()) - 1;
  }

  void add_side(int idx, Face f, Vertex v) {
    const Point c = CGAL::centroid(f->vertex(0)->point(), f->vertex(1)->point(), f->vertex(2)->point());
    const Vec3 d = in_.frame.to_world({c.x(), c.y()}) - out_.positions[std::size_t(v->info().index)];
    out_.side[std::size_t(idx)] += normalize(d);
  }

  void emit_edges() {
    std::size_t next = 0;  // into kinds_, in the same order
    for (auto e = cdt_.finite_edges_begin(); e != cdt_.finite_edges_end(); ++e) {
      if (!cdt_.is_constrained(*e)) continue;
      const Face f = e->first;
      const Face g = f->neighbor(e->second);
      const Vertex a = f->vertex(CDT::cw(e->second)), b = f->vertex(CDT::ccw(e->second));
      const std::uint8_t kind = kinds_[next++];
      if (kind != kBoundary) out_.constrained_edges.push_back({world(a), world(b), kind});
      // Steiner points on the boundary: new vertices on a constrained edge
      // with the domain on one side only.
      if (in_domain(cdt_, f) == in_domain(cdt_, g)) continue;
      for (const Vertex v : {a, b})
        if (v->info().boundary < 0 && kind == kBoundary) out_.boundary_steiner.push_back(world(v));
    }
    for (Vec3& s : out_.side) s = normalize(s);
  }

  const PolygonCdtInput& in_;
  CDT cdt_;
  std::vector<Vec2> loop_;
  /// The last inserted vertex: its face, current when asked (inserting a
  /// constraint flips faces away), is where the next walk starts.
  Vertex last_;
  Face hint(Vertex cell) const {
    const Vertex from = cell != Vertex() ? cell : last_;
    return from == Vertex() ? Face() : from->face();
  }
  Vec2 hint_lo_;
  double hint_scale_ = 0;
  int hint_side_ = 1;
  std::vector<Vertex> hint_cells_;
  std::vector<std::vector<int>> edge_cells_;  // boundary edges (index into loop_) by hint cell
  bool truncated_ = false;
  std::map<CDT::Constraint_id, std::uint8_t> kind_;
  std::vector<std::uint8_t> kinds_;  // of the constrained edges, in finite_edges order
  PolygonCdtOutput out_;
};

}  // namespace

PolygonCdtOutput triangulate_constrained(const PolygonCdtInput& input) { return Builder(input).run(); }

}  // namespace penumbra
