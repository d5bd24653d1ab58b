// The report JSON (README.md, section 'File formats'): fixed keys; extra keys are additions.
#include <sys/resource.h>

#include <nlohmann/json.hpp>

#include "io/atomic_file.h"
#include "pipeline/pipeline.h"

namespace penumbra {
namespace {

nlohmann::json rgb(const RgbD& c) { return {c.r, c.g, c.b}; }

nlohmann::json timings(const Timings& t) {
  return {{"load", t.load}, {"mesh", t.mesh}, {"direct", t.direct},
          {"solve", t.solve}, {"render", t.render}, {"total", t.total}};
}

/// The process's peak resident memory so far (MB; Linux reports kB), and
/// per input polygon (kB).
nlohmann::json memory(std::size_t polygons) {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  const double mb = double(usage.ru_maxrss) / 1024.0;
  return {{"peak_MB", mb}, {"per_polygon_kB", polygons > 0 ? 1024.0 * mb / double(polygons) : 0.0}};
}

}  // namespace

void write_report(const std::string& path, const ReportInput& in) {
  nlohmann::json j;
  j["penumbra_version"] = PENUMBRA_VERSION;
  j["command"] = in.command;
  j["scene"] = in.scene_path;
  j["threads"] = in.threads;
  j["timings_s"] = timings(in.timings);
  j["memory"] = memory(in.polygons);
  nlohmann::json counts = {{"polygons", in.polygons}, {"lights", 0}, {"elements", in.elements},
                           {"vertices", in.vertices}, {"rays", 0},
                           {"discontinuities", {{"d0", 0}, {"d1", 0}, {"d2", 0}}},
                           {"pairs", {{"total", 0}, {"culled", 0}, {"unoccluded", 0},
                                      {"partial", 0}, {"umbra", 0}}}};
  nlohmann::json solver = {{"method", "none"}, {"iterations", 0}, {"residual", 0.0},
                           {"emitted", 0.0}, {"absorbed", 0.0}};
  if (const LitScene* lit = in.lit) {
    counts["lights"] = lit->scene.lights.size();
    counts["rays"] = lit->rays;
    counts["pairs"] = {{"total", lit->pairs.total}, {"culled", lit->pairs.culled},
                       {"unoccluded", lit->pairs.unoccluded}, {"partial", lit->pairs.partial},
                       {"umbra", lit->pairs.umbra}};
    const SolveResult& s = lit->solve;
    // Powers in W, as the mean over the three channels; per channel beside.
    solver = {{"method", s.method}, {"iterations", s.iterations}, {"residual", s.residual},
              {"emitted", s.emitted.mean()}, {"absorbed", s.absorbed.mean()},
              {"escaped", s.escaped.mean()}, {"emitted_rgb", rgb(s.emitted)},
              {"absorbed_rgb", rgb(s.absorbed)}, {"escaped_rgb", rgb(s.escaped)},
              {"form_factor_matrix_stored", s.matrix_stored}, {"solution_elements", s.elements},
              {"links", s.links}, {"cluster_links", s.cluster_links}, {"clusters", s.clusters},
              {"hierarchy_nodes", s.nodes}, {"interpolated_vertices", s.interpolated_vertices}};
    const DiscontinuityStats& d = lit->discontinuities;
    counts["discontinuities"] = {{"d0", d.traced[0]}, {"d1", d.traced[1]}, {"d2", d.traced[2]},
                                 {"arrangement_edges", {{"d0", d.arrangement_edges[0]},
                                                        {"d1", d.arrangement_edges[1]},
                                                        {"d2", d.arrangement_edges[2]}}},
                                 {"arrangement_vertices", d.arrangement_vertices},
                                 {"arrangement_faces", d.arrangement_faces},
                                 {"pairs_traced", d.pairs_traced},
                                 {"eee", d.eee},
                                 {"eee_candidate_pairs", d.eee_candidate_pairs}};
    j["mesh"] = {{"method", lit->mesh_method}, {"max_edge", lit->max_edge},
                 {"direct", lit->direct_method}, {"adaptive_passes", lit->adaptive_passes_run},
                 {"adaptive_points", lit->adaptive_points}, {"vertex_budget", lit->vertex_budget},
                 {"mesh_tolerance", lit->mesh_tolerance}};
    if (lit->estimated_error >= 0) j["mesh"]["estimated_direct_error"] = lit->estimated_error;
    if (lit->simplified.tolerance > 0)
      j["mesh"]["simplify"] = {{"tolerance", lit->simplified.tolerance},
                               {"triangles_before", lit->simplified.triangles_before},
                               {"triangles_after", lit->mesh.triangle_count()},
                               {"largest_change", lit->simplified.worst}};
    j["stage_timings_s"] = {{"events", d.events_s}, {"arrangement", d.arrangement_s},
                            {"triangulation", d.triangulation_s}};
    j["warnings"] = lit->warnings;
  }
  j["counts"] = counts;
  j["solver"] = solver;
  write_file_atomically(path, j.dump(2) + "\n");
}

}  // namespace penumbra
