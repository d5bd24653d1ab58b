// The discontinuity mesher (Heckbert 1992; Lischinski, Tampieri & Greenberg
// 1992): shadow boundaries traced per (light, receiver) pair, arranged exactly
// per receiver, then meshed as constraints.
#include <algorithm>
#include <array>
#include <set>
#include <span>
#include <tuple>

#include <tbb/parallel_for.h>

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
    for (const auto& s : per_job[k]) ++out.stats.traced[int(s.kind)];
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

/// The contact lines of every polygon: the D0 contact traces on their
/// receivers, which lie on the occluder's boundary too. Each once, whichever
/// lights traced it.
std::vector<std::vector<std::array<Vec3, 2>>> contact_lines(const Scene& scene, const DiscontinuityBoundaries& b) {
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
  return lines;
}

/// Rows of points along `line` at distance d on either side, about 2d
/// apart, kept where they lie inside the polygon `loop` by more than d / 2.
void grading_row(const Frame& frame, std::span<const Vec2> loop, const std::array<Vec3, 2>& line, double d,
                 std::vector<Vec3>& out) {
  const Vec2 a = frame.to_local(line[0]), b = frame.to_local(line[1]);
  const double len = length(b - a);
  if (!(len > d)) return;
  const Vec2 u = (b - a) * (1 / len), w{-u.y, u.x};
  const int n = std::max(1, int(std::ceil(len / (2 * d))));
  for (int i = 0; i < n; ++i) {
    const Vec2 along = a + u * (len * (i + 0.5) / n);
    for (const double side : {d, -d}) {
      const Vec2 q = along + w * side;
      if (point_in_polygon(loop, q) && boundary_distance(loop, q) > 0.5 * d) out.push_back(frame.to_world(q));
    }
  }
}

/// A boundary layer at contact lines: the indirect light there has a
/// logarithmic profile (a point at height h above the floor sees the floor
/// within about h of the foot, which the contact darkens), which one linear
/// element over max_edge smears into a bright band. Rows of vertices at
/// max_edge / 2, / 4, ... resolve it geometrically, as boundary layers are
/// meshed in finite elements.
std::vector<std::vector<Vec3>> contact_grading(const Scene& scene, const DiscontinuityBoundaries& b,
                                               const MeshingOptions& opt) {
  const auto lines = contact_lines(scene, b);
  std::vector<std::vector<Vec3>> out(scene.polygons.size());
  for (std::size_t p = 0; p < lines.size(); ++p) {
    if (lines[p].empty()) continue;
    const Frame frame = Frame::from_polygon(scene.polygons[p].vertices);
    std::vector<Vec2> loop;
    for (const Vec3& v : scene.polygons[p].vertices) loop.push_back(frame.to_local(v));
    for (const auto& line : lines[p])
      for (int k = 1; k <= opt.contact_grading; ++k) grading_row(frame, loop, line, opt.max_edge / double(1 << k), out[p]);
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
  const auto grading = contact_grading(scene, boundaries, opt);
  opt.extra_points.resize(scene.polygons.size());
  for (std::size_t p = 0; p < grading.size(); ++p)
    opt.extra_points[p].insert(opt.extra_points[p].end(), grading[p].begin(), grading[p].end());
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
