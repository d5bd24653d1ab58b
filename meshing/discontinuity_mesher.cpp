// The discontinuity mesher (Heckbert 1992; Lischinski, Tampieri & Greenberg
// 1992): shadow boundaries traced per (light, receiver) pair, arranged exactly
// per receiver, then meshed as constraints.
#include <algorithm>
#include <array>
#include <set>
#include <span>
#include <tuple>

#include <tbb/parallel_for.h>

#include "geometry/box_tree.h"
#include "geometry/polygon.h"
#include "meshing/arrangement.h"
#include "meshing/polygon_mesher.h"
#include "visibility/shaft.h"
#include "scene/scene.h"
#include "util/log.h"

namespace penumbra {
namespace {

struct PairJob {
  int light, receiver;
  const std::vector<int>* occluders;  // owned by the PairTable
};

std::vector<PairJob> partial_pairs(const Scene& scene, const PairTable& pairs) {
  std::vector<PairJob> jobs;
  for (int l : scene.lights)
    for (int r = 0; r < int(scene.polygons.size()); ++r)
      if (r != l && pairs(l, r) == PairClass::partial) jobs.push_back({l, r, pairs.occluders(l, r)});
  return jobs;
}

void trace_all(const Scene& scene, const Visibility& vis, const std::vector<PairJob>& jobs,
               const EventOptions& opt, DiscontinuityBoundaries& out) {
  std::vector<std::vector<TracedSegment>> per_job(jobs.size());
  Progress progress("shadow events", jobs.size());
  tbb::parallel_for(std::size_t(0), jobs.size(), [&](std::size_t k) {
    per_job[k] = trace_events(scene, jobs[k].light, jobs[k].receiver, *jobs[k].occluders, vis, opt);
    progress.advance();
  });
  progress.done();
  out.traces.assign(scene.polygons.size(), {});
  for (std::size_t k = 0; k < jobs.size(); ++k) {  // serial: order independent of threads
    auto& dst = out.traces[std::size_t(jobs[k].receiver)];
    dst.insert(dst.end(), per_job[k].begin(), per_job[k].end());
    for (const auto& s : per_job[k]) {
      ++out.stats.traced[int(s.kind)];
      out.stats.eee += s.type == EventType::eee;
    }
    out.stats.eee_candidate_pairs += jobs[k].occluders->size() >= 2;
  }
  out.stats.pairs_traced = jobs.size();
}

/// The parts of [a, b] inside a simple 2D loop: cut at every crossing of
/// its edges, each piece kept when its middle is inside.
std::vector<std::array<Vec2, 2>> inside_parts(const Vec2& a, const Vec2& b, const std::vector<Vec2>& loop) {
  std::vector<double> cuts{0.0, 1.0};
  const Vec2 d = b - a;
  for (std::size_t i = 0, k = loop.size(); i < k; ++i) {
    const Vec2 &p = loop[i], e = loop[(i + 1) % k] - loop[i];
    const double den = cross(d, e);
    if (den == 0) continue;  // parallel: the ends of other edges cut there
    const double t = cross(p - a, e) / den, u = cross(p - a, d) / den;
    if (t > 0 && t < 1 && u >= 0 && u <= 1) cuts.push_back(t);
  }
  std::sort(cuts.begin(), cuts.end());
  cuts.erase(std::unique(cuts.begin(), cuts.end()), cuts.end());  // a crossing at a corner of the loop
  std::vector<std::array<Vec2, 2>> out;
  for (std::size_t i = 0; i + 1 < cuts.size(); ++i)
    if (point_in_polygon(loop, a + d * (0.5 * (cuts[i] + cuts[i + 1]))))
      out.push_back({a + d * cuts[i], a + d * cuts[i + 1]});
  return out;
}

/// Where a light's edge lies on a receiver (a ceiling light flush with a
/// wall): the receiver sees the light's front on one side of the edge and
/// its back (nothing) on the other, a jump in value (D0), which the events
/// of occluders do not trace (the pair may have none). Each edge of a light
/// within tol of a receiver's plane, clipped to the receiver, is a D0
/// contact trace of that pair, with the light as its occluder: its vertices
/// then get a copy per side, each the limit from its side, and the contact
/// grading refines toward it.
void add_light_edges(const Scene& scene, const PairTable& pairs, DiscontinuityBoundaries& out) {
  const double tol = conforming_tolerance(scene);
  for (int l : scene.lights) {
    const ScenePolygon& light = scene.polygons[std::size_t(l)];
    for (int r = 0; r < int(scene.polygons.size()); ++r) {
      const ScenePolygon& rec = scene.polygons[std::size_t(r)];
      // A receiver in the light's own plane (a ceiling around a flush light)
      // sees none of it on either side: nothing jumps there.
      if (r == l || std::abs(dot(light.normal, rec.normal)) > 1 - 1e-9 || pairs(l, r) == PairClass::culled) continue;
      const auto on = [&](const Vec3& x) { return std::abs(rec.plane.signed_distance(x)) <= tol; };
      std::vector<Vec2> loop;  // made only for a receiver some light edge lies on
      Frame f;
      for (std::size_t i = 0, k = light.vertices.size(); i < k; ++i) {
        const Vec3 &a = light.vertices[i], &b = light.vertices[(i + 1) % k];
        if (!on(a) || !on(b)) continue;
        if (loop.empty()) {
          f = Frame::from_polygon(rec.vertices);
          for (const Vec3& v : rec.vertices) loop.push_back(f.to_local(v));
        }
        for (const auto& [p, q] : inside_parts(f.to_local(a), f.to_local(b), loop)) {
          if (length(q - p) <= tol) continue;
          out.traces[std::size_t(r)].push_back(
              {f.to_world(p), f.to_world(q), DiscontinuityKind::d0, EventType::contact, l, r, l});
          ++out.stats.traced[int(DiscontinuityKind::d0)];
        }
      }
    }
  }
}

/// Arranges each receiver's traces into its constraints, in 3D, and the
/// points where they meet its boundary (for the neighbours to share).
void arrange_all(const Scene& scene, DiscontinuityBoundaries& out) {
  const ConformingBoundary cb(scene, conforming_tolerance(scene));  // the welded corners
  const std::size_t n = scene.polygons.size();
  std::vector<ReceiverArrangement> arr(n);
  std::vector<Frame> frames(n);
  Progress progress("arrangements", n);
  tbb::parallel_for(std::size_t(0), n, [&](std::size_t r) {
    progress.advance();
    if (out.traces[r].empty()) return;
    const auto& corners = cb.corners(int(r));
    frames[r] = Frame::from_polygon(corners);
    std::vector<Vec2> loop;
    for (const Vec3& c : corners) loop.push_back(frames[r].to_local(c));
    std::vector<LabeledSegment2> segs;
    for (const auto& t : out.traces[r])
      segs.push_back({frames[r].to_local(t.a), frames[r].to_local(t.b), std::uint8_t(t.kind)});
    arr[r] = build_receiver_arrangement(loop, segs, feature_tolerance(scene));
  });
  progress.done();
  out.constraints.assign(n, {});
  for (std::size_t r = 0; r < n; ++r) {
    for (const auto& e : arr[r].edges) {
      out.constraints[r].push_back({frames[r].to_world(e.a), frames[r].to_world(e.b), e.kind});
      ++out.stats.arrangement_edges[e.kind];
    }
    for (const Vec2& p : arr[r].boundary_points) out.boundary_points.push_back(frames[r].to_world(p));
    out.stats.arrangement_vertices += arr[r].vertices;
    out.stats.arrangement_faces += arr[r].faces;
  }
}

/// Whether some vertex of p lies in front of q's plane by more than tol.
bool reaches_in_front(const ScenePolygon& p, const ScenePolygon& q, double tol) {
  return std::any_of(p.vertices.begin(), p.vertices.end(),
                     [&](const Vec3& v) { return q.plane.signed_distance(v) > tol; });
}

/// The edges of q lying in p's plane (within tol), when q stands in front of
/// p (no vertex behind it) and p reaches in front of q: a concave junction,
/// where each polygon sees the other's light from beside the line (a box's
/// side on a floor, a room's wall under its ceiling).
std::vector<std::array<Vec3, 2>> junction_edges(const ScenePolygon& p, const ScenePolygon& q, double tol) {
  std::vector<std::array<Vec3, 2>> out;
  const bool in_front = std::all_of(q.vertices.begin(), q.vertices.end(),
                                    [&](const Vec3& v) { return p.plane.signed_distance(v) >= -tol; });
  if (!in_front || !reaches_in_front(q, p, tol) || !reaches_in_front(p, q, tol)) return out;
  for (std::size_t i = 0, k = q.vertices.size(); i < k; ++i) {
    const Vec3 &a = q.vertices[i], &b = q.vertices[(i + 1) % k];
    const auto on_p = [&](const Vec3& x) { return std::abs(p.plane.signed_distance(x)) <= tol; };
    if (on_p(a) && on_p(b)) out.push_back({a, b});
  }
  return out;
}

Bounds3 segment_bounds(const std::array<Vec3, 2>& s) {
  Bounds3 box;
  box.extend(s[0]);
  box.extend(s[1]);
  return box;
}

/// Per polygon, a box tree over its lines (items: positions in its list).
std::vector<BoxTree> line_trees(const std::vector<std::vector<std::array<Vec3, 2>>>& lines) {
  std::vector<BoxTree> out;
  for (const auto& list : lines) {
    std::vector<Bounds3> boxes;
    for (const auto& line : list) boxes.push_back(segment_bounds(line));
    out.emplace_back(boxes);
  }
  return out;
}

/// Whether a line of `lines` (in `tree`) lies along e and overlaps it: a
/// contact that a shadow already traced (perhaps in pieces), whose rows a
/// junction's would only crowd.
bool covered(const BoxTree& tree, const std::vector<std::array<Vec3, 2>>& lines, const std::array<Vec3, 2>& e,
             double tol) {
  const Bounds3 box = segment_bounds(e);
  bool found = false;
  tree.query([&](const Bounds3& b) { return b.overlaps(box, tol); },
             [&](int i) {
               const auto& [a, c] = lines[std::size_t(i)];
               found = segment_distance(e[0], e[1], a) <= tol && segment_distance(e[0], e[1], c) <= tol;
               return !found;
             });
  return found;
}

/// The contact lines of every polygon: the D0 contact traces on their
/// receivers, which lie on the occluder's boundary too, and every concave
/// junction of two polygons (junction_edges, either way round), which no
/// shadow traces where no light's occluder stands (a room's corners) but
/// where the indirect light has the same profile. Each once: a trace
/// whichever lights traced it, a junction (the first of a pair's two ways
/// that has edges) where no trace lies along it.
std::vector<std::vector<std::array<Vec3, 2>>> contact_lines(const Scene& scene, const DiscontinuityBoundaries& b,
                                                            bool junctions) {
  std::vector<std::vector<std::array<Vec3, 2>>> lines(scene.polygons.size());
  std::set<std::array<double, 7>> seen;
  auto add = [&](int polygon, Vec3 a, Vec3 c) {
    if (std::tie(c.x, c.y, c.z) < std::tie(a.x, a.y, a.z)) std::swap(a, c);
    if (seen.insert({double(polygon), a.x, a.y, a.z, c.x, c.y, c.z}).second) lines[std::size_t(polygon)].push_back({a, c});
  };
  for (std::size_t r = 0; r < b.traces.size(); ++r)
    for (const TracedSegment& t : b.traces[r]) {
      if (t.type != EventType::contact) continue;
      add(int(r), t.a, t.b);
      if (t.occluder >= 0) add(t.occluder, t.a, t.b);
    }
  if (!junctions) return lines;
  const double tol = conforming_tolerance(scene);
  const auto traced = line_trees(lines);
  std::vector<Bounds3> boxes;
  for (const ScenePolygon& p : scene.polygons) boxes.push_back(p.bounds);
  const BoxTree tree(boxes);
  for (int p = 0; p < int(scene.polygons.size()); ++p) {
    const ScenePolygon& pp = scene.polygons[std::size_t(p)];
    for (const int q : tree.collect([&](const Bounds3& box) { return box.overlaps(pp.bounds, tol); })) {
      if (q <= p) continue;
      const ScenePolygon& qq = scene.polygons[std::size_t(q)];
      auto edges = junction_edges(pp, qq, tol);
      if (edges.empty()) edges = junction_edges(qq, pp, tol);
      for (const auto& e : edges)
        for (const int x : {p, q})
          if (!covered(traced[std::size_t(x)], lines[std::size_t(x)], e, tol)) add(x, e[0], e[1]);
    }
  }
  return lines;
}

/// Rows of points along `line` at distance d on either side, about
/// `spacing` apart, kept where they lie inside the polygon `loop` by more
/// than d / 2.
void grading_row(const Frame& frame, std::span<const Vec2> loop, const std::array<Vec3, 2>& line, double d,
                 double spacing, std::vector<Vec3>& out) {
  const Vec2 a = frame.to_local(line[0]), b = frame.to_local(line[1]);
  const double len = length(b - a);
  if (!(len > d)) return;
  const Vec2 u = (b - a) * (1 / len), w{-u.y, u.x};
  const int n = std::max(1, int(std::ceil(len / spacing)));
  for (int i = 0; i < n; ++i) {
    const Vec2 along = a + u * (len * (i + 0.5) / n);
    for (const double side : {d, -d}) {
      const Vec2 q = along + w * side;
      if (point_in_polygon(loop, q) && boundary_distance(loop, q) > 0.5 * d) out.push_back(frame.to_world(q));
    }
  }
}

/// A boundary layer at contact lines and junctions: the indirect light
/// there has a logarithmic profile (a point at height h above the floor
/// sees the floor within about h of the foot, which the contact darkens),
/// which one linear element over max_edge smears into a bright band. Rows
/// of vertices at max_edge / 2, / 4, ... resolve it geometrically, as
/// boundary layers are meshed in finite elements: the first
/// contact_grading rows as extra points (each about twice its distance
/// apart, so the elements between them stay well shaped), then
/// contact_fine_rows more, as far apart as the last of those, as late
/// points (`late`): elements thin across the line and long along it, as
/// the light is, for a fraction of the vertices of well-shaped ones.
std::vector<std::vector<Vec3>> contact_grading(const Scene& scene, const DiscontinuityBoundaries& b,
                                               const MeshingOptions& opt, std::vector<std::vector<Vec3>>& late) {
  const auto lines = contact_lines(scene, b, opt.interreflection);
  std::vector<std::vector<Vec3>> out(scene.polygons.size());
  late.assign(scene.polygons.size(), {});
  const double coarsest_spacing = 2 * opt.max_edge / double(1 << std::max(0, opt.contact_grading));
  for (std::size_t p = 0; p < lines.size(); ++p) {
    if (lines[p].empty()) continue;
    const Frame frame = Frame::from_polygon(scene.polygons[p].vertices);
    std::vector<Vec2> loop;
    for (const Vec3& v : scene.polygons[p].vertices) loop.push_back(frame.to_local(v));
    for (const auto& line : lines[p]) {
      for (int k = 1; k <= opt.contact_grading; ++k) {
        const double d = opt.max_edge / double(1 << k);
        grading_row(frame, loop, line, d, 2 * d, out[p]);
      }
      const int fine = opt.interreflection && opt.contact_grading > 0 ? opt.contact_fine_rows : 0;
      for (int k = opt.contact_grading + 1; k <= opt.contact_grading + fine; ++k)
        grading_row(frame, loop, line, opt.max_edge / double(1 << k), coarsest_spacing, late[p]);
    }
  }
  return out;
}

}  // namespace

DiscontinuityBoundaries trace_boundaries(const Scene& scene, const Visibility& vis, const PairTable& pairs,
                                         const EventOptions& events) {
  DiscontinuityBoundaries out;
  Timer t;
  trace_all(scene, vis, partial_pairs(scene, pairs), events, out);
  add_light_edges(scene, pairs, out);
  out.stats.events_s = t.seconds();
  t.reset();
  arrange_all(scene, out);
  out.stats.arrangement_s = t.seconds();
  return out;
}

DiscontinuityMesh mesh_boundaries(const Scene& scene, const DiscontinuityBoundaries& boundaries,
                                  const MeshingOptions& options) {
  MeshingOptions opt = options;
  if (!(opt.max_edge > 0)) opt.max_edge = default_max_edge(scene);
  std::vector<std::vector<Vec3>> fine;
  const auto grading = contact_grading(scene, boundaries, opt, fine);
  opt.extra_points.resize(scene.polygons.size());
  opt.late_points.resize(scene.polygons.size());
  for (std::size_t p = 0; p < grading.size(); ++p) {
    opt.extra_points[p].insert(opt.extra_points[p].end(), grading[p].begin(), grading[p].end());
    opt.late_points[p].insert(opt.late_points[p].end(), fine[p].begin(), fine[p].end());
  }
  DiscontinuityMesh out;
  out.traces = boundaries.traces;
  out.stats = boundaries.stats;
  Timer t;
  ConformingBoundary cb(scene, conforming_tolerance(scene));
  cb.subdivide(opt.max_edge);
  for (const Vec3& p : boundaries.boundary_points) cb.add_point(p);
  // A late point on a polygon's border is a border point, of its neighbours
  // too (the triangulation takes only those inside).
  for (const auto& points : opt.late_points)
    for (const Vec3& p : points) cb.add_point(p);
  out.mesh = mesh_polygons(scene, cb, boundaries.constraints, opt, &out.meshing, &out.edges);
  out.stats.triangulation_s = t.seconds();
  return out;
}

DiscontinuityMesh mesh_discontinuity(const Scene& scene, const Visibility& vis, const PairTable& pairs,
                                     const MeshingOptions& options, const EventOptions& events) {
  return mesh_boundaries(scene, trace_boundaries(scene, vis, pairs, events), options);
}

}  // namespace penumbra
