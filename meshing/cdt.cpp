// CGAL's constrained Delaunay triangulation and Delaunay refinement.
#include "meshing/cdt.h"

#include <CGAL/Constrained_Delaunay_triangulation_2.h>
#include <CGAL/Delaunay_mesh_face_base_2.h>
#include <CGAL/Delaunay_mesh_size_criteria_2.h>
#include <CGAL/Delaunay_mesh_vertex_base_2.h>
#include <CGAL/Delaunay_mesher_2.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>

#include <cmath>

#include "util/error.h"

namespace penumbra {
namespace {

struct VertexInfo {
  int boundary = -1;  // index into the input boundary loop, -1 for Steiner points
  int index = -1;     // index in the output
};

// Constraints do not cross (an arrangement resolved every intersection
// before), but rounding the arrangement's exact points to double can make two
// nearly touching segments cross by an ulp: Exact_predicates_tag handles that.
using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Vb = CGAL::Triangulation_vertex_base_with_info_2<VertexInfo, K, CGAL::Delaunay_mesh_vertex_base_2<K>>;
using Fb = CGAL::Delaunay_mesh_face_base_2<K>;
using Tds = CGAL::Triangulation_data_structure_2<Vb, Fb>;
using CDT = CGAL::Constrained_Delaunay_triangulation_2<K, Tds, CGAL::Exact_predicates_tag>;
using Criteria = CGAL::Delaunay_mesh_size_criteria_2<CDT>;
using Point = K::Point_2;

Point to_cgal(const Vec2& p) { return {p.x, p.y}; }

/// Marks the faces inside the polygon: those that cannot be reached from the
/// infinite face without crossing a constrained edge (as CGAL's mesher does;
/// interior constraints lie inside the boundary, so they change nothing).
void mark_domain(CDT& cdt) {
  for (auto f = cdt.all_faces_begin(); f != cdt.all_faces_end(); ++f) f->set_in_domain(true);
  std::vector<CDT::Face_handle> stack{cdt.infinite_face()};
  cdt.infinite_face()->set_in_domain(false);
  while (!stack.empty()) {
    const auto f = stack.back();
    stack.pop_back();
    for (int i = 0; i < 3; ++i) {
      const auto g = f->neighbor(i);
      if (!g->is_in_domain() || cdt.is_constrained({f, i})) continue;
      g->set_in_domain(false);
      stack.push_back(g);
    }
  }
}

}  // namespace

PolygonCdtOutput triangulate_constrained(const PolygonCdtInput& in) {
  const Frame& fr = in.frame;
  std::vector<Vec2> loop;
  loop.reserve(in.boundary.size());
  for (const Vec3& p : in.boundary) loop.push_back(fr.to_local(p));

  CDT cdt;
  std::vector<CDT::Vertex_handle> handles;
  for (std::size_t i = 0; i < loop.size(); ++i) {
    auto v = cdt.insert(to_cgal(loop[i]));
    v->info().boundary = int(i);
    handles.push_back(v);
  }
  for (std::size_t i = 0; i < handles.size(); ++i) {
    auto a = handles[i], b = handles[(i + 1) % handles.size()];
    if (a != b) cdt.insert_constraint(a, b);
  }
  for (const auto& s : in.constraints) {
    const Point a = to_cgal(fr.to_local(s[0])), b = to_cgal(fr.to_local(s[1]));
    if (a != b) cdt.insert_constraint(a, b);
  }

  if (in.max_edge > 0) {
    const double sin_min = std::sin(in.min_angle_deg * 3.14159265358979323846 / 180.0);
    // Seeds: none. Faces reachable from infinity without crossing a constraint
    // are outside; everything else (the polygon) is refined.
    CGAL::refine_Delaunay_mesh_2(cdt, Criteria(sin_min * sin_min, in.max_edge));
  }
  mark_domain(cdt);

  PolygonCdtOutput out;
  int next = 0;
  for (auto v = cdt.finite_vertices_begin(); v != cdt.finite_vertices_end(); ++v) {
    const int b = v->info().boundary;
    // Boundary vertices keep their exact 3D position: conforming needs the
    // neighbour's copy to be bitwise equal.
    out.positions.push_back(b >= 0 ? in.boundary[std::size_t(b)]
                                   : fr.to_world({v->point().x(), v->point().y()}));
    v->info().index = next++;
  }
  for (auto f = cdt.finite_faces_begin(); f != cdt.finite_faces_end(); ++f) {
    if (!f->is_in_domain()) continue;
    out.triangles.push_back({f->vertex(0)->info().index, f->vertex(1)->info().index,
                             f->vertex(2)->info().index});
  }
  // Steiner points on the boundary: new vertices on a constrained edge that
  // has the domain on one side only.
  for (auto e = cdt.finite_edges_begin(); e != cdt.finite_edges_end(); ++e) {
    if (!cdt.is_constrained(*e)) continue;
    const auto f = e->first;
    const auto g = f->neighbor(e->second);
    const bool fin = !cdt.is_infinite(f) && f->is_in_domain();
    const bool gin = !cdt.is_infinite(g) && g->is_in_domain();
    if (fin == gin) continue;
    for (int k : {CDT::cw(e->second), CDT::ccw(e->second)}) {
      const auto v = f->vertex(k);
      if (v->info().boundary < 0)
        out.boundary_steiner.push_back(out.positions[std::size_t(v->info().index)]);
    }
  }
  if (out.triangles.empty()) throw RunError("constrained triangulation produced no triangle");
  return out;
}

}  // namespace penumbra
