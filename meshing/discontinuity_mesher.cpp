// The discontinuity mesher (Heckbert 1992; Lischinski, Tampieri & Greenberg
// 1992): shadow boundaries traced per (light, receiver) pair, arranged exactly
// per receiver, then meshed as constraints.
#include <tbb/parallel_for.h>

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

/// Arranges each receiver's traces into its constraints, in 3D, and the
/// points where they meet its boundary (for the neighbours to share).
void arrange_all(const Scene& scene, DiscontinuityBoundaries& out) {
  const ConformingBoundary cb(scene, conforming_tolerance(scene));  // the welded corners
  const std::size_t n = scene.polygons.size();
  std::vector<ReceiverArrangement> arr(n);
  std::vector<Frame> frames(n);
  tbb::parallel_for(std::size_t(0), n, [&](std::size_t r) {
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

}  // namespace

DiscontinuityBoundaries trace_boundaries(const Scene& scene, const Visibility& vis, const PairTable& pairs,
                                         const EventOptions& events) {
  DiscontinuityBoundaries out;
  Timer t;
  trace_all(scene, vis, partial_pairs(scene, pairs), events, out);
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
  DiscontinuityMesh out;
  out.traces = boundaries.traces;
  out.stats = boundaries.stats;
  Timer t;
  ConformingBoundary cb(scene, conforming_tolerance(scene));
  cb.subdivide(opt.max_edge);
  for (const Vec3& p : boundaries.boundary_points) cb.add_point(p);
  out.mesh = mesh_polygons(scene, cb, boundaries.constraints, opt, &out.meshing, &out.edges);
  out.stats.triangulation_s = t.seconds();
  return out;
}

DiscontinuityMesh mesh_discontinuity(const Scene& scene, const Visibility& vis, const PairTable& pairs,
                                     const MeshingOptions& options, const EventOptions& events) {
  return mesh_boundaries(scene, trace_boundaries(scene, vis, pairs, events), options);
}

}  // namespace penumbra
