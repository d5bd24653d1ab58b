// Critical surfaces between a light and the occluders of one receiver, traced
// onto the receiver: the extremal VE and EV wedges and the contact edges of
// Heckbert 1992 ("Discontinuity meshing for radiosity"), Lischinski, Tampieri &
// Greenberg 1992 ("Discontinuity meshing for accurate radiosity") and Drettakis
// & Fiume 1994 ("A fast shadow algorithm for area light sources using
// backprojection"), and the EEE surfaces of two occluder edges and a light
// edge, traced as polylines. Plain double geometry: the arrangement that
// consumes the segments is exact, this file only has to find them.
//
// Lights are assumed convex (scene lights are quads and triangles): a light
// vertex is extremal when the whole light lies on one side of its wedge.
#include <algorithm>
#include <array>
#include <functional>
#include <map>
#include <numeric>
#include <optional>

#include "geometry/box_tree.h"
#include "meshing/discontinuity.h"
#include "meshing/events_internal.h"
#include "scene/scene.h"
#include "visibility/visibility.h"

namespace penumbra {

// ---- The occluders as one welded soup -----------------------------------------

namespace {

using events::HalfSpace;
using events::Piece;

/// A face along an edge: which way it extends from the edge.
struct Incidence {
  int polygon = -1;
  Vec3 inward;      // unit, in the face's plane, perpendicular to the edge, into the face
  Vec3 normal;      // the face's unit normal
  double size = 0;  // the face's bounding-box diagonal
};
struct TopoEdge {
  int a = -1, b = -1;  // welded vertices
  std::vector<Incidence> faces;
};
struct Corner {
  int polygon = -1;
  bool reflex = false;
};
/// Occluder polygons with welded vertices: which faces share an edge (the
/// faces of one closed object) and which edges and corners meet at a vertex.
struct Topology {
  std::vector<Vec3> points;
  std::vector<TopoEdge> edges;
  std::vector<std::vector<int>> vertex_edges;  // welded vertex -> incident edges
  std::vector<std::vector<Corner>> corners;    // welded vertex -> face corners at it
};

std::size_t find_root(std::vector<std::size_t>& parent, std::size_t i) {
  while (parent[i] != i) i = parent[i] = parent[parent[i]];
  return i;
}

/// Welds points closer than tol: sort along a direction that no axis-aligned
/// grid of vertices is perpendicular to (so a wall of equal x does not make the
/// sweep quadratic), union the neighbours within tol along it. Returns the id
/// of each point; `unique` gets one position per id (its first point).
std::vector<int> weld(std::span<const Vec3> pts, double tol, std::vector<Vec3>& unique) {
  const Vec3 dir = normalize(Vec3{1, 1.4142135623730951, 1.7320508075688772});
  const std::size_t n = pts.size();
  std::vector<std::size_t> order(n), parent(n);
  std::vector<double> key(n);
  for (std::size_t i = 0; i < n; ++i) key[i] = dot(dir, pts[i]);
  std::iota(order.begin(), order.end(), 0);
  std::iota(parent.begin(), parent.end(), 0);
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return key[a] < key[b]; });
  for (std::size_t k = 0; k < n; ++k)
    for (std::size_t j = k + 1; j < n && key[order[j]] - key[order[k]] <= tol; ++j) {
      if (distance(pts[order[j]], pts[order[k]]) > tol) continue;
      const std::size_t ra = find_root(parent, order[j]), rb = find_root(parent, order[k]);
      parent[std::max(ra, rb)] = std::min(ra, rb);  // root: the smallest index
    }
  std::vector<int> id(n), root_id(n, -1);
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t r = find_root(parent, i);
    if (root_id[r] < 0) {
      root_id[r] = int(unique.size());
      unique.push_back(pts[r]);
    }
    id[i] = root_id[r];
  }
  return id;
}

void add_edge(Topology& t, std::map<std::pair<int, int>, int>& index, int a, int b, const Incidence& f) {
  const auto key = std::minmax(a, b);
  auto [it, fresh] = index.emplace(key, int(t.edges.size()));
  if (fresh) {
    t.edges.push_back({a, b, {}});
    t.vertex_edges[std::size_t(a)].push_back(it->second);
    t.vertex_edges[std::size_t(b)].push_back(it->second);
  }
  t.edges[std::size_t(it->second)].faces.push_back(f);
}

/// A corner is reflex when the next vertex lies more than tol to the right of
/// the incoming edge's line (seen from the front).
bool reflex_corner(const ScenePolygon& p, std::size_t i, double tol) {
  const std::size_t n = p.vertices.size();
  const Vec3 e_in = p.vertices[i] - p.vertices[(i + n - 1) % n];
  const Vec3 e_out = p.vertices[(i + 1) % n] - p.vertices[i];
  const double l = length(e_in);
  return l > 0 && dot(cross(e_in, e_out), p.normal) / l < -tol;
}

Topology build_topology(const Scene& scene, std::span<const int> occluders, double weld_tol, double tol) {
  std::vector<Vec3> pts;
  for (int o : occluders)
    for (const Vec3& v : scene.polygons[std::size_t(o)].vertices) pts.push_back(v);
  Topology t;
  const std::vector<int> id = weld(pts, weld_tol, t.points);
  t.vertex_edges.resize(t.points.size());
  t.corners.resize(t.points.size());
  std::map<std::pair<int, int>, int> index;
  std::size_t base = 0;
  for (int o : occluders) {
    const ScenePolygon& p = scene.polygons[std::size_t(o)];
    const std::size_t n = p.vertices.size();
    const double size = length(p.bounds.diagonal());
    for (std::size_t i = 0; i < n; ++i) {
      const int a = id[base + i], b = id[base + (i + 1) % n];
      t.corners[std::size_t(a)].push_back({o, reflex_corner(p, i, tol)});
      if (a == b) continue;  // edge shorter than the weld tolerance
      const Vec3 inward = normalize(cross(p.normal, p.vertices[(i + 1) % n] - p.vertices[i]));
      add_edge(t, index, a, b, {o, inward, p.normal, size});
    }
    base += n;
  }
  return t;
}

// ---- One (light, receiver) pair ---------------------------------------------

struct Context {
  const Scene& scene;
  int light = -1, receiver = -1;
  double tol = 0;                // SceneTolerances::length
  std::vector<Vec3> light_poly;  // the light clipped to the receiver's front
  Plane light_plane, receiver_plane;
  HalfSpace light_front;  // receiver points behind the light get nothing
  events::ReceiverClip clip;
  Topology topo;
};

/// Drops consecutive vertices closer than tol (clip_polygon repeats vertices
/// that lie on the clipping plane).
std::vector<Vec3> drop_repeats(std::vector<Vec3> poly, double tol) {
  std::vector<Vec3> out;
  for (const Vec3& p : poly)
    if (out.empty() || distance(out.back(), p) > tol) out.push_back(p);
  while (out.size() > 1 && distance(out.front(), out.back()) <= tol) out.pop_back();
  return out;
}

std::optional<Context> make_context(const Scene& scene, int light, int receiver,
                                    std::span<const int> occluders) {
  const double tol = SceneTolerances::of(scene).length;
  const ScenePolygon& L = scene.polygons[std::size_t(light)];
  const ScenePolygon& R = scene.polygons[std::size_t(receiver)];
  // Only the part of the light in front of the receiver lights its front.
  std::vector<Vec3> lp = drop_repeats(clip_polygon(L.vertices, R.plane, tol), tol);
  if (lp.size() < 3) return std::nullopt;
  std::vector<int> occ;
  for (int o : occluders)
    if (o != light && o != receiver) occ.push_back(o);
  return Context{scene,
                 light,
                 receiver,
                 tol,
                 std::move(lp),
                 L.plane,
                 R.plane,
                 HalfSpace{L.normal, L.vertices[0]},
                 events::ReceiverClip(R.vertices, tol),
                 build_topology(scene, occ, SceneTolerances::of(scene).coincident, tol)};
}

// ---- Critical surfaces --------------------------------------------------------

/// Which sides of a plane a set of signed distances reaches, beyond tol.
struct Sides {
  bool pos = false, neg = false;
  void add(double d, double tol) {
    pos = pos || d > tol;
    neg = neg || d < -tol;
  }
  bool one_side() const { return pos != neg; }  // not split, not all in the plane
};

/// One traced piece of a VE or EV wedge and what generated it.
struct Event {
  Piece piece;
  EventType type = EventType::ve;
  DiscontinuityKind kind = DiscontinuityKind::d2;
  int occluder = -1;
  Vec3 apex, f0, f1;               // VE: light vertex, occluder edge; EV: occluder vertex, light edge
  std::vector<Vec3> face_normals;  // of the occluder's faces at its feature
  long long group = -1;            // D1: light edge x occluder edge, one critical surface
};

const Vec3& other_end(const Topology& t, int edge, int vertex) {
  const TopoEdge& e = t.edges[std::size_t(edge)];
  return t.points[std::size_t(e.a == vertex ? e.b : e.a)];
}

bool contact_edge(const Context& c, const TopoEdge& e) {
  return std::abs(c.receiver_plane.signed_distance(c.topo.points[std::size_t(e.a)])) <= c.tol &&
         std::abs(c.receiver_plane.signed_distance(c.topo.points[std::size_t(e.b)])) <= c.tol;
}

/// The light vertex is extremal: the whole (convex) light lies on one side of the wedge.
bool light_one_side(const Context& c, const Vec3& apex, const Vec3& m) {
  Sides s;
  for (const Vec3& l : c.light_poly) s.add(dot(m, l - apex), c.tol);
  return s.one_side();
}

/// Silhouette edge seen within the wedge plane m: every face along the edge
/// lies on one side of the wedge (for the two faces of a closed object this is
/// "exactly one of them faces the apex"; a free boundary edge always is one).
/// A face's side is its inward direction's offset over its own size; faces
/// within tol of the wedge (seen edge-on) count on neither side.
bool silhouette(const TopoEdge& e, const Vec3& m, double tol) {
  Sides s;
  for (const Incidence& f : e.faces) s.add(dot(m, f.inward) * f.size, tol);
  return s.one_side();
}

bool face_in_plane(const ScenePolygon& p, const Vec3& point, const Vec3& m, double tol) {
  return std::all_of(p.vertices.begin(), p.vertices.end(),
                     [&](const Vec3& q) { return std::abs(dot(m, q - point)) <= tol; });
}

/// The occluder lies locally on one side of the wedge at its vertex w: every
/// edge at w ends on one side or in the plane, and no face has a reflex corner
/// at w unless it lies in the plane (a reflex corner spans more than a
/// half-plane, so any other plane through w cuts it).
bool occluder_one_side(const Context& c, int w, const Vec3& m) {
  const Vec3& p = c.topo.points[std::size_t(w)];
  Sides s;
  for (int e : c.topo.vertex_edges[std::size_t(w)]) s.add(dot(m, other_end(c.topo, e, w) - p), c.tol);
  if (!s.one_side()) return false;
  for (const Corner& k : c.topo.corners[std::size_t(w)])
    if (k.reflex && !face_in_plane(c.scene.polygons[std::size_t(k.polygon)], p, m, c.tol)) return false;
  return true;
}

long long group_key(const Context& c, std::size_t light_edge, int edge) {
  return (long long)light_edge * (long long)c.topo.edges.size() + edge;
}

/// D1 (Heckbert 1992): the wedge holds a light edge and an occluder edge, so
/// seen from the wedge the occluder edge projects onto the light edge's line
/// and the hidden area changes linearly across it. Parallel edges are the
/// common case, but coplanar ones suffice (tests/test_events.cpp measures
/// it). For a VE wedge: a light edge at v has its far end within the length
/// tolerance of the plane, i.e. it leaves the plane at an angle below
/// tol / |edge| (scene-relative, ~1e-9 rad for edges of the scene's size).
void ve_group(const Context& c, std::size_t v, int edge, const Vec3& m, Event& ev) {
  const std::size_t n = c.light_poly.size();
  const Vec3& p = c.light_poly[v];
  for (const std::size_t j : {v, (v + n - 1) % n}) {  // the edges leaving and entering v
    const Vec3& q = c.light_poly[j == v ? (v + 1) % n : j];
    if (std::abs(dot(m, q - p)) > c.tol) continue;
    ev.group = group_key(c, j, edge);
    ev.kind = DiscontinuityKind::d1;
    return;
  }
}

/// D1 for an EV wedge: an occluder edge at w has its far end within tol of the
/// plane. The segment is then named after that edge's face.
void ev_group(const Context& c, int w, std::size_t light_edge, const Vec3& m, Event& ev) {
  const Vec3& p = c.topo.points[std::size_t(w)];
  for (int e : c.topo.vertex_edges[std::size_t(w)]) {
    if (std::abs(dot(m, other_end(c.topo, e, w) - p)) > c.tol) continue;
    ev.group = group_key(c, light_edge, e);
    ev.kind = DiscontinuityKind::d1;
    ev.occluder = c.topo.edges[std::size_t(e)].faces[0].polygon;
    return;
  }
}

void add_pieces(const Context& c, Event proto, const Vec3& m, std::vector<HalfSpace> region,
                std::vector<Event>& out) {
  region.push_back(c.light_front);
  for (const Piece& p : c.clip.trace_plane(m, proto.apex, region)) {
    proto.piece = p;
    out.push_back(proto);
  }
}

/// VE wedge: light vertex v x occluder edge e. Its trace is the shadow of e
/// cast from v, the points x with [v, x] meeting e (events::ve_region), which
/// keeps only the part of e between the receiver and v without any explicit
/// clipping of e.
void add_ve(const Context& c, std::size_t v, int edge, std::vector<Event>& out) {
  const TopoEdge& e = c.topo.edges[std::size_t(edge)];
  const Vec3& p = c.light_poly[v];
  const Vec3 &a = c.topo.points[std::size_t(e.a)], &b = c.topo.points[std::size_t(e.b)];
  Vec3 m;
  if (!events::wedge_normal(p, a, b, c.tol, m) || !light_one_side(c, p, m) || !silhouette(e, m, c.tol))
    return;
  Event ev;
  ev.type = EventType::ve;
  ev.occluder = e.faces[0].polygon;
  ev.apex = p;
  ev.f0 = a;
  ev.f1 = b;
  for (const Incidence& f : e.faces) ev.face_normals.push_back(f.normal);
  ve_group(c, v, edge, m, ev);
  add_pieces(c, std::move(ev), m, events::ve_region(p, a, b, m), out);
}

/// EV wedge: occluder vertex w x light edge. Its trace is the light edge seen
/// through w, the points w + mu (w - l), mu >= 0 (events::ev_region). A plane
/// through an edge of a planar light never cuts the light near that edge, so
/// only the occluder's side is tested.
void add_ev(const Context& c, int w, std::size_t j, std::vector<Event>& out) {
  const Vec3& p = c.topo.points[std::size_t(w)];
  const Vec3& l0 = c.light_poly[j];
  const Vec3& l1 = c.light_poly[(j + 1) % c.light_poly.size()];
  if (std::abs(c.light_plane.signed_distance(p)) <= c.tol) return;  // the wedge is the light's plane
  Vec3 m;
  if (!events::wedge_normal(p, l0, l1, c.tol, m) || !occluder_one_side(c, w, m)) return;
  Event ev;
  ev.type = EventType::ev;
  ev.occluder = c.topo.corners[std::size_t(w)][0].polygon;
  ev.apex = p;
  ev.f0 = l0;
  ev.f1 = l1;
  for (const Corner& k : c.topo.corners[std::size_t(w)])
    ev.face_normals.push_back(c.scene.polygons[std::size_t(k.polygon)].normal);
  ev_group(c, w, j, m, ev);
  add_pieces(c, std::move(ev), m, events::ev_region(p, l0, l1, m), out);
}

std::vector<Event> enumerate_events(const Context& c) {
  std::vector<Event> out;
  for (std::size_t v = 0; v < c.light_poly.size(); ++v) {
    // A vertex on the receiver's plane (from the horizon clip) casts no shadow on it.
    if (c.receiver_plane.signed_distance(c.light_poly[v]) <= c.tol) continue;
    for (std::size_t e = 0; e < c.topo.edges.size(); ++e)  // contact edges are their own shadow
      if (!contact_edge(c, c.topo.edges[e])) add_ve(c, v, int(e), out);
  }
  for (std::size_t w = 0; w < c.topo.points.size(); ++w) {
    // A vertex touching the receiver: its cone meets the receiver only at w.
    if (std::abs(c.receiver_plane.signed_distance(c.topo.points[w])) <= c.tol) continue;
    for (std::size_t j = 0; j < c.light_poly.size(); ++j) add_ev(c, int(w), j, out);
  }
  return out;
}

// ---- Trimming by visibility -----------------------------------------------------

/// The critical line through a receiver point x: light feature, occluder feature, x.
struct CriticalLine {
  Vec3 light, occluder, x;
};

CriticalLine critical_line(const Event& ev, const Vec3& x) {
  if (ev.type == EventType::ve)
    return {ev.apex, lerp(ev.f0, ev.f1, events::crossing_parameter(ev.f0, ev.f1, ev.apex, x - ev.apex)), x};
  return {lerp(ev.f0, ev.f1, events::crossing_parameter(ev.f0, ev.f1, x, ev.apex - x)), ev.apex, x};
}

/// How far short of the occluder feature both halves of a critical line stop.
/// The BVH holds float copies of the occluder's faces at the feature, and the
/// line touches them there; a point `step` along the line lies step * sin(angle)
/// from each face's plane, which must exceed a few (4) Visibility epsilons.
/// Grazing angles are capped at 1/64 rad, so the step stays below 256 epsilons
/// (~2e-3 of the scene's magnitude); a line closer than that to a face is
/// ambiguous in float anyway. Evaluated once, at the piece's midpoint.
double nudge_step(const Event& ev, const Visibility& vis) {
  const CriticalLine l = critical_line(ev, lerp(ev.piece.a, ev.piece.b, 0.5));
  const Vec3 d = normalize(l.x - l.light);
  double s = 1;
  for (const Vec3& n : ev.face_normals) s = std::min(s, std::abs(dot(n, d)));
  return 4 * vis.epsilon() / std::max(s, 1.0 / 64);
}

/// The critical line reaches x unblocked: light to occluder and occluder to x,
/// each half stopping `step` short of the occluder feature, which must not
/// block its own critical line. Visibility moves the other ends (on the light
/// and on the receiver) off their surfaces by itself.
bool line_clear(const Visibility& vis, const CriticalLine& l, double step) {
  const Vec3 d = normalize(l.x - l.light);
  if (distance(l.x, l.occluder) > step && vis.occluded(l.occluder + d * step, l.x)) return false;
  if (distance(l.light, l.occluder) > step && vis.occluded(l.light, l.occluder - d * step)) return false;
  return true;
}

std::vector<Piece> trim(const Event& ev, const Visibility& vis, const EventOptions& opt, double tol) {
  if (!opt.trim) return {ev.piece};
  const double step = nudge_step(ev, vis);
  const Piece& p = ev.piece;
  auto clear = [&](double t) { return line_clear(vis, critical_line(ev, lerp(p.a, p.b, t)), step); };
  std::vector<Piece> out;
  for (const auto& [t0, t1] : events::visible_intervals(clear, opt.trim_samples, opt.trim_bisections)) {
    const Piece q{lerp(p.a, p.b, t0), lerp(p.a, p.b, t1)};
    if (distance(q.a, q.b) > tol) out.push_back(q);
  }
  return out;
}

// ---- EEE surfaces -----------------------------------------------------------------

/// One line of an EEE critical surface (Teller 1992, "Computing the antipenumbra of an area light
/// source", SIGGRAPH '92; Drettakis & Fiume 1994): from a point l of a light edge through two
/// occluder edges, met at q1 and then q2, to x on the receiver's plane. The lines meeting three
/// skew lines rule a quadric, so the surface's trace on the receiver is a conic.
struct EeeLine {
  Vec3 l, q1, q2, x;
};

/// The EEE line from l meeting the edge e1 and then the edge e2, and going on to the receiver's
/// plane: the plane through l and e1 cuts e2's line at q2, and the line l q2 crosses e1's line in
/// that plane at q1. None where it misses either segment, meets them in the other order or turns
/// away from the receiver.
std::optional<EeeLine> eee_line(const Context& c, const Vec3& l, const TopoEdge& e1, const TopoEdge& e2) {
  const Vec3 &a1 = c.topo.points[std::size_t(e1.a)], &b1 = c.topo.points[std::size_t(e1.b)];
  const Vec3 &a2 = c.topo.points[std::size_t(e2.a)], &b2 = c.topo.points[std::size_t(e2.b)];
  const Vec3 n = cross(a1 - l, b1 - l);
  const double along = dot(n, b2 - a2);
  // Below this e2 runs in the plane (or parallel to it): no single line, and
  // the divisions lose every digit.
  constexpr double kParallel = 1e-12;
  if (!(std::abs(along) > kParallel * length(n) * length(b2 - a2))) return std::nullopt;
  const double s2 = dot(n, l - a2) / along;
  if (s2 < 0 || s2 > 1) return std::nullopt;
  const Vec3 q2 = a2 + (b2 - a2) * s2, d = q2 - l;
  const double across = dot(cross(b1 - a1, d), n);
  if (!(std::abs(across) > kParallel * length(b1 - a1) * length(d) * length(n))) return std::nullopt;
  const double s1 = dot(cross(l - a1, d), n) / across;
  if (s1 < 0 || s1 > 1) return std::nullopt;
  const Vec3 q1 = a1 + (b1 - a1) * s1;
  const double u1 = dot(q1 - l, d) / dot(d, d), toward = dot(c.receiver_plane.normal, d);
  if (!(u1 > 0 && u1 < 1) || !(toward < 0)) return std::nullopt;
  const double ux = -c.receiver_plane.signed_distance(l) / toward;
  if (!(ux > 1)) return std::nullopt;
  return EeeLine{l, q1, q2, l + d * ux};
}

/// The line grazes both occluders: each edge is a silhouette seen within the plane through the
/// line and that edge (else the line passes into the occluder there, and nothing changes on it).
bool eee_critical(const Context& c, const EeeLine& k, const TopoEdge& e1, const TopoEdge& e2) {
  for (const TopoEdge* e : {&e1, &e2}) {
    Vec3 m;
    if (!events::wedge_normal(k.l, c.topo.points[std::size_t(e->a)], c.topo.points[std::size_t(e->b)], c.tol, m) ||
        !silhouette(*e, m, c.tol))
      return false;
  }
  return true;
}

/// The EEE line reaches the receiver unblocked but at its two occluder edges: its three parts
/// each stop `step` short of them, as line_clear's halves do (nudge_step, with the faces of both
/// edges).
bool eee_clear(const Visibility& vis, const EeeLine& k, const TopoEdge& e1, const TopoEdge& e2) {
  const Vec3 d = normalize(k.x - k.l);
  double s = 1;
  for (const TopoEdge* e : {&e1, &e2})
    for (const Incidence& f : e->faces) s = std::min(s, std::abs(dot(f.normal, d)));
  const double step = 4 * vis.epsilon() / std::max(s, 1.0 / 64);
  const std::array<Vec3, 4> from{k.l, k.q1 + d * step, k.q2 + d * step, k.x};
  const std::array<Vec3, 4> to{k.q1 - d * step, k.q2 - d * step, k.x, k.x};
  for (std::size_t i = 0; i < 3; ++i)
    if (dot(to[i] - from[i], d) > 0 && vis.occluded(from[i], to[i])) return false;
  return true;
}

/// An edge that some point of the light sees as a silhouette: one face along it faces the point
/// and another faces away, or it bounds an open surface. The sides are linear in the point, so
/// the light's corners decide for the whole (convex) light.
bool silhouette_from_light(const Context& c, const TopoEdge& e) {
  if (e.faces.size() < 2) return true;
  const Vec3& a = c.topo.points[std::size_t(e.a)];
  for (const Vec3& v : c.light_poly) {
    Sides s;
    for (const Incidence& f : e.faces) s.add(dot(f.normal, v - a), c.tol);
    if (s.pos && s.neg) return true;
  }
  return false;
}

/// Where an EEE line through e meets everything beyond e: the box of e and its shadows cast from
/// the light's corners onto the receiver's plane (each point's shadow from the convex light is
/// the convex hull of its shadows from the corners); the receiver's whole box where a corner does
/// not cast e onto the plane.
Bounds3 beyond_box(const Context& c, const TopoEdge& e) {
  Bounds3 box;
  for (const int end : {e.a, e.b}) {
    const Vec3& p = c.topo.points[std::size_t(end)];
    box.extend(p);
    for (const Vec3& v : c.light_poly) {
      const double hv = c.receiver_plane.signed_distance(v), hp = c.receiver_plane.signed_distance(p);
      if (!(hv > hp && hp > 0)) return c.scene.polygons[std::size_t(c.receiver)].bounds;
      box.extend(v + (p - v) * (hv / (hv - hp)));
    }
  }
  return box;
}

/// The trace of one EEE surface between t0 and t1 along the light edge [l0, l1], as a polyline
/// whose chords stray at most `error` from the conic (each chord split at its middle parameter
/// until its middle point is that close, 2^10 chords at most), clipped to the receiver.
void eee_polyline(const Context& c, const std::function<std::optional<EeeLine>(double)>& at, double t0,
                  const Vec3& x0, double t1, const Vec3& x1, double error, int depth, std::vector<Piece>& out) {
  constexpr int kMostSplits = 10;
  const double tm = 0.5 * (t0 + t1);
  const std::optional<EeeLine> m = at(tm);
  if (m && depth < kMostSplits && (depth == 0 || segment_distance(x0, x1, m->x) > error)) {
    eee_polyline(c, at, t0, x0, tm, m->x, error, depth + 1, out);
    eee_polyline(c, at, tm, m->x, t1, x1, error, depth + 1, out);
    return;
  }
  for (const Piece& p : c.clip.clip_segment(x0, x1)) out.push_back(p);
}

/// The EEE surface of the light edge j and the occluder edges e1 (nearer the light) and e2:
/// where along the light edge its lines exist, graze both occluders and (with trimming) reach the
/// receiver, each run traced as a polyline within 1e-4 of the receiver's size. A surface
/// spanning less than 1/(2 trim_samples) of the light edge can be missed.
void add_eee(const Context& c, std::size_t j, int e1, int e2, const Visibility& vis, const EventOptions& opt,
             std::vector<TracedSegment>& out) {
  const Vec3& l0 = c.light_poly[j];
  const Vec3& l1 = c.light_poly[(j + 1) % c.light_poly.size()];
  const TopoEdge &f1 = c.topo.edges[std::size_t(e1)], &f2 = c.topo.edges[std::size_t(e2)];
  const std::function<std::optional<EeeLine>(double)> at = [&](double t) -> std::optional<EeeLine> {
    const std::optional<EeeLine> k = eee_line(c, lerp(l0, l1, t), f1, f2);
    if (!k || !eee_critical(c, *k, f1, f2) || (opt.trim && !eee_clear(vis, *k, f1, f2))) return std::nullopt;
    return k;
  };
  const double error = 1e-4 * length(c.scene.polygons[std::size_t(c.receiver)].bounds.diagonal());
  std::vector<Piece> pieces;
  for (const auto& [t0, t1] :
       events::visible_intervals([&](double t) { return at(t).has_value(); }, 2 * opt.trim_samples, opt.trim_bisections)) {
    const std::optional<EeeLine> a = at(t0), b = at(t1);
    if (a && b) eee_polyline(c, at, t0, a->x, t1, b->x, error, 0, pieces);
  }
  for (const Piece& p : pieces)
    if (distance(p.a, p.b) > c.tol)
      out.push_back({p.a, p.b, DiscontinuityKind::d2, EventType::eee, c.light, c.receiver, f2.faces[0].polygon});
}

/// Every EEE surface of the pair: a light edge and two silhouette edges that do not meet, the
/// second in the box beyond the first (beyond_box, by a box tree over the edges).
void add_eee_surfaces(const Context& c, const Visibility& vis, const EventOptions& opt,
                      std::vector<TracedSegment>& out) {
  std::vector<int> edges;
  for (std::size_t e = 0; e < c.topo.edges.size(); ++e)
    if (!contact_edge(c, c.topo.edges[e]) && silhouette_from_light(c, c.topo.edges[e])) edges.push_back(int(e));
  std::vector<Bounds3> boxes;
  for (int e : edges) {
    Bounds3 b;
    b.extend(c.topo.points[std::size_t(c.topo.edges[std::size_t(e)].a)]);
    b.extend(c.topo.points[std::size_t(c.topo.edges[std::size_t(e)].b)]);
    boxes.push_back(b);
  }
  const BoxTree tree(boxes);
  for (int e1 : edges) {
    const TopoEdge& f1 = c.topo.edges[std::size_t(e1)];
    const Bounds3 beyond = beyond_box(c, f1);
    tree.query([&](const Bounds3& b) { return b.overlaps(beyond, c.tol); }, [&](int k) {
      const int e2 = edges[std::size_t(k)];
      const TopoEdge& f2 = c.topo.edges[std::size_t(e2)];
      if (e2 != e1 && f2.a != f1.a && f2.a != f1.b && f2.b != f1.a && f2.b != f1.b)
        for (std::size_t j = 0; j < c.light_poly.size(); ++j) add_eee(c, j, e1, e2, vis, opt, out);
      return true;
    });
  }
}

// ---- Output ---------------------------------------------------------------------

/// Union of the collinear pieces of one D1 surface: its VE wedges (from both
/// ends of the light edge) and EV wedges (from both ends of the occluder
/// edge) cover overlapping parts of one line; each part is emitted once.
std::vector<Piece> merge_collinear(const std::vector<Piece>& pieces, double tol) {
  const Piece* longest = &pieces[0];
  for (const Piece& p : pieces)
    if (distance(p.a, p.b) > distance(longest->a, longest->b)) longest = &p;
  const Vec3 o = longest->a, dir = normalize(longest->b - longest->a);
  struct Span {
    double t0, t1;
    Vec3 p0, p1;
  };
  std::vector<Span> spans;
  for (const Piece& p : pieces) {
    const double ta = dot(p.a - o, dir), tb = dot(p.b - o, dir);
    spans.push_back(ta <= tb ? Span{ta, tb, p.a, p.b} : Span{tb, ta, p.b, p.a});
  }
  std::sort(spans.begin(), spans.end(), [](const Span& x, const Span& y) { return x.t0 < y.t0; });
  std::vector<Piece> out;
  Span cur = spans[0];
  for (const Span& s : spans) {
    if (s.t0 > cur.t1 + tol) {
      out.push_back({cur.p0, cur.p1});
      cur = s;
    } else if (s.t1 > cur.t1) {
      cur.t1 = s.t1;
      cur.p1 = s.p1;
    }
  }
  out.push_back({cur.p0, cur.p1});
  return out;
}

TracedSegment segment_of(const Context& c, const Piece& p, EventType type, DiscontinuityKind kind,
                         int occluder) {
  return {p.a, p.b, kind, type, c.light, c.receiver, occluder};
}

void add_contacts(const Context& c, std::vector<TracedSegment>& out) {
  for (const TopoEdge& e : c.topo.edges) {
    if (!contact_edge(c, e)) continue;
    const Vec3 &a = c.topo.points[std::size_t(e.a)], &b = c.topo.points[std::size_t(e.b)];
    for (const Piece& p : c.clip.clip_segment(a, b))
      out.push_back(segment_of(c, p, EventType::contact, DiscontinuityKind::d0, e.faces[0].polygon));
  }
}

void emit(const Context& c, const std::vector<Event>& evs, const Visibility& vis, const EventOptions& opt,
          std::vector<TracedSegment>& out) {
  struct Group {
    std::vector<Piece> pieces;
    bool has_ve = false;
    int occluder = -1;
  };
  std::map<long long, Group> d1;
  for (const Event& ev : evs)
    for (const Piece& p : trim(ev, vis, opt, c.tol)) {
      if (ev.group < 0) {
        out.push_back(segment_of(c, p, ev.type, ev.kind, ev.occluder));
        continue;
      }
      Group& g = d1[ev.group];
      if (g.pieces.empty()) g.occluder = ev.occluder;
      g.has_ve = g.has_ve || ev.type == EventType::ve;
      g.pieces.push_back(p);
    }
  for (const auto& [key, g] : d1)
    for (const Piece& p : merge_collinear(g.pieces, c.tol))
      out.push_back(
          segment_of(c, p, g.has_ve ? EventType::ve : EventType::ev, DiscontinuityKind::d1, g.occluder));
}

}  // namespace

std::vector<TracedSegment> trace_events(const Scene& scene, int light, int receiver,
                                        std::span<const int> occluders, const Visibility& vis,
                                        const EventOptions& options) {
  std::vector<TracedSegment> out;
  const std::optional<Context> c = make_context(scene, light, receiver, occluders);
  if (!c) return out;
  add_contacts(*c, out);
  emit(*c, enumerate_events(*c), vis, options, out);
  if (options.eee) add_eee_surfaces(*c, vis, options, out);
  return out;
}

}  // namespace penumbra
