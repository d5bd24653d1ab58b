// A lit mesh no denser than its light needs: OpenMesh's Decimater, polygon by
// polygon, with a module of our own that keeps the interpolated radiosity
// within a bound of the solved value at every vertex removed so far.
//
// The module follows ModHausdorffT (Klein, Liebich & Strasser 1996, mesh
// reduction with error control): each face keeps the vertices collapsed into
// it, with their solved radiosity; a collapse is legal only when, after it,
// every one of them (and the vertex removed) lies in a triangle of the new
// one-ring whose linear interpolation is within the bound. Polygon borders,
// the two sides of D0 lines (a border of the polygon's own mesh, since their
// vertices are split) and D1 lines are locked: the boundaries where the light
// jumps or kinks stay as they were traced.
#include <algorithm>
#include <cmath>
#include <unordered_map>

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModBaseT.hh>

#include "geometry/box_tree.h"
#include "geometry/polygon.h"
#include "pipeline/pipeline.h"
#include "util/log.h"

namespace penumbra {
namespace {

struct Traits : public OpenMesh::DefaultTraits {
  using Point = OpenMesh::Vec3d;
  VertexAttributes(OpenMesh::Attributes::Status);
  FaceAttributes(OpenMesh::Attributes::Status);
  EdgeAttributes(OpenMesh::Attributes::Status);
  HalfedgeAttributes(OpenMesh::Attributes::Status);
};
using PolyMesh = OpenMesh::TriMesh_ArrayKernelT<Traits>;

RgbD to_rgbd(const Rgb& c) { return {double(c.r), double(c.g), double(c.b)}; }

/// The bound and what it is measured against, shared by all polygons.
struct Bound {
  double tolerance = 0;  // relative to the value there
  double floor = 0;      // W/m^2: so that the dark keeps no more than the light needs
  double allowed(const RgbD& b, int c) const { return tolerance * (std::max(b[c], 0.0) + floor); }
};

/// The decimation module: legal collapses keep every sample within the
/// bound. A template because OpenMesh's DECIMATING_MODULE wants one; it is
/// used on PolyMesh only.
template <class MeshT>
class ModRadianceT : public OpenMesh::Decimater::ModBaseT<MeshT> {
 public:
  DECIMATING_MODULE(ModRadianceT, MeshT, Radiance);
  using Face = typename MeshT::FaceHandle;
  using Point = typename MeshT::Point;
  struct Sample {
    Point p;
    RgbD b;
  };

  explicit ModRadianceT(MeshT& mesh) : Base(mesh, false), mesh_(mesh) { mesh_.add_property(samples_); }
  ~ModRadianceT() override { mesh_.remove_property(samples_); }
  /// The bound, the radiosity property and the polygon's normal.
  void configure(const Bound& bound, OpenMesh::VPropHandleT<RgbD> b, const Point& normal) {
    bound_ = bound;
    b_ = b;
    normal_ = normal;
  }
  double worst() const { return worst_; }

  float collapse_priority(const CollapseInfo& ci) override {
    std::vector<Face> faces;
    std::vector<Sample> samples;
    for (auto f : mesh_.vf_range(ci.v0)) {
      if (f != ci.fl && f != ci.fr) faces.push_back(f);
      const auto& s = mesh_.property(samples_, f);
      samples.insert(samples.end(), s.begin(), s.end());
    }
    samples.push_back({ci.p0, mesh_.property(b_, ci.v0)});
    // The collapse tried in place: v0 moved onto v1, with v1's value.
    const RgbD b0 = mesh_.property(b_, ci.v0);
    mesh_.set_point(ci.v0, ci.p1);
    mesh_.property(b_, ci.v0) = mesh_.property(b_, ci.v1);
    const double e = excess(faces, samples);
    mesh_.set_point(ci.v0, ci.p0);
    mesh_.property(b_, ci.v0) = b0;
    return e <= 0 ? float(1 + e) : float(Base::ILLEGAL_COLLAPSE);  // the smallest error first
  }

  /// The samples of the faces around v1 and of the two deleted faces, and v0,
  /// go to the face of the new one-ring that covers each.
  void postprocess_collapse(const CollapseInfo& ci) override {
    std::vector<Face> faces;
    std::vector<Sample> samples;
    const auto take = [&](Face f) {
      auto& s = mesh_.property(samples_, f);
      samples.insert(samples.end(), s.begin(), s.end());
      s.clear();
    };
    for (auto f : mesh_.vf_range(ci.v1)) {
      faces.push_back(f);
      take(f);
    }
    for (Face f : {ci.fl, ci.fr})
      if (f.is_valid()) take(f);
    samples.push_back({ci.p0, mesh_.property(b_, ci.v0)});
    for (const Sample& s : samples)
      for (Face f : faces) {
        RgbD b;
        if (!interpolate(f, s.p, b)) continue;
        for (int c = 0; c < 3; ++c) worst_ = std::max(worst_, std::abs(b[c] - s.b[c]) / bound_.allowed(s.b, c));
        mesh_.property(samples_, f).push_back(s);
        break;
      }
  }

 private:
  std::array<typename MeshT::VertexHandle, 3> corners(Face f) const {
    std::array<typename MeshT::VertexHandle, 3> v;
    std::size_t k = 0;
    for (auto h : mesh_.fv_range(f)) v[k++] = h;
    return v;
  }
  /// Twice the face's area, signed by the polygon's normal.
  double twice_area(Face f) const {
    const auto v = corners(f);
    const Point &a = mesh_.point(v[0]), &b = mesh_.point(v[1]), &c = mesh_.point(v[2]);
    return OpenMesh::dot(OpenMesh::cross(b - a, c - a), normal_);
  }
  /// Not turned over, and not flatter than 1e-6 of its longest edge: the
  /// triangulation's 20-degree angles never come close, so only a collapse
  /// that folds a fan makes one.
  bool well_shaped(Face f) const {
    const auto v = corners(f);
    double longest = 0;
    for (std::size_t k = 0; k < 3; ++k)
      longest = std::max(longest, (mesh_.point(v[k]) - mesh_.point(v[(k + 1) % 3])).sqrnorm());
    return twice_area(f) > 1e-6 * longest;
  }
  /// The face's linear interpolation at p, false when p is outside it.
  bool interpolate(Face f, const Point& p, RgbD& out) const {
    const auto v = corners(f);
    const Point &a = mesh_.point(v[0]), &b = mesh_.point(v[1]), &c = mesh_.point(v[2]);
    const double twice = twice_area(f);
    if (!(twice > 0)) return false;
    const double wa = OpenMesh::dot(OpenMesh::cross(b - p, c - p), normal_) / twice;
    const double wb = OpenMesh::dot(OpenMesh::cross(c - p, a - p), normal_) / twice;
    const double wc = 1 - wa - wb;
    constexpr double kInside = -1e-9;  // barycentric rounding of a point on a shared edge
    if (wa < kInside || wb < kInside || wc < kInside) return false;
    out = mesh_.property(b_, v[0]) * wa + mesh_.property(b_, v[1]) * wb + mesh_.property(b_, v[2]) * wc;
    return true;
  }
  /// The largest excess of a sample over the bound in `faces` as they are
  /// now (<= 0: all within); +inf when a face turned over or a sample lies in
  /// none of them.
  double excess(const std::vector<Face>& faces, const std::vector<Sample>& samples) const {
    for (Face f : faces)
      if (!well_shaped(f)) return HUGE_VAL;
    double worst = -1;
    for (const Sample& s : samples) {
      bool found = false;
      for (Face f : faces) {
        RgbD b;
        if (!interpolate(f, s.p, b)) continue;
        for (int c = 0; c < 3; ++c) worst = std::max(worst, std::abs(b[c] - s.b[c]) / bound_.allowed(s.b, c) - 1);
        found = true;
        break;
      }
      if (!found) return HUGE_VAL;
    }
    return worst;
  }

  MeshT& mesh_;
  Bound bound_;
  OpenMesh::VPropHandleT<RgbD> b_;
  Point normal_;
  OpenMesh::FPropHandleT<std::vector<Sample>> samples_;
  double worst_ = 0;  // the largest sample error over its bound, of the collapses made
};

/// The polygon's vertices and triangles as an OpenMesh mesh, with their
/// radiosity, side and index in `mesh`; false when OpenMesh cannot hold the
/// triangles (an edge shared by three of them), and the polygon stays as it is.
struct PolygonMesh {
  PolyMesh m;
  OpenMesh::VPropHandleT<RgbD> b;
  OpenMesh::VPropHandleT<int> source;  // vertex of the lit mesh
};

bool build(const Mesh& mesh, const std::vector<int>& tris, PolygonMesh& pm) {
  pm.m.add_property(pm.b);
  pm.m.add_property(pm.source);
  std::unordered_map<int, PolyMesh::VertexHandle> local;
  for (int t : tris)
    for (int v : mesh.triangles[std::size_t(t)])
      if (!local.count(v)) {
        const Vec3& p = mesh.positions[std::size_t(v)];
        const auto h = pm.m.add_vertex({p.x, p.y, p.z});
        pm.m.property(pm.b, h) = to_rgbd(mesh.radiosity[std::size_t(v)]);
        pm.m.property(pm.source, h) = v;
        local[v] = h;
      }
  for (int t : tris) {
    const auto& f = mesh.triangles[std::size_t(t)];
    if (!pm.m.add_face(local[f[0]], local[f[1]], local[f[2]]).is_valid()) return false;
  }
  return true;
}

/// Locks the polygon's border (with both sides of its D0 lines) and every
/// vertex on one of its D0 or D1 edges.
void lock(PolygonMesh& pm, const std::vector<std::array<Vec3, 2>>& edges, const std::vector<std::uint8_t>& kinds,
          double tol) {
  std::vector<std::array<Vec3, 2>> d0_d1;
  for (std::size_t e = 0; e < edges.size(); ++e)
    if (kinds[e] <= 1) d0_d1.push_back(edges[e]);
  const SegmentTree locked(std::move(d0_d1));
  for (auto v : pm.m.vertices()) {
    const auto q = pm.m.point(v);
    const Vec3 p{q[0], q[1], q[2]};
    pm.m.status(v).set_locked(pm.m.is_boundary(v) || locked.holds(p, p, tol));
  }
}

/// Appends polygon p to `out`: its decimated mesh, or its triangles as they are.
void append(const Mesh& mesh, const std::vector<int>& tris, const PolygonMesh* pm, int p, Mesh& out) {
  std::vector<std::array<int, 3>> kept;  // in the lit mesh's vertex numbers
  if (!pm)
    for (int t : tris) kept.push_back(mesh.triangles[std::size_t(t)]);
  else
    for (auto f : pm->m.faces()) {
      std::array<int, 3> tri{};
      std::size_t k = 0;
      for (auto v : pm->m.fv_range(f)) tri[k++] = pm->m.property(pm->source, v);
      kept.push_back(tri);
    }
  std::unordered_map<int, int> index;
  const auto vertex = [&](int v) {
    auto [it, fresh] = index.try_emplace(v, int(out.positions.size()));
    if (fresh) {
      out.positions.push_back(mesh.positions[std::size_t(v)]);
      out.vertex_polygon.push_back(p);
      out.radiosity.push_back(mesh.radiosity[std::size_t(v)]);
      out.vertex_side.push_back(mesh.side_of(std::size_t(v)));
    }
    return it->second;
  };
  for (const auto& t : kept) {
    out.triangles.push_back({vertex(t[0]), vertex(t[1]), vertex(t[2])});
    out.triangle_polygon.push_back(p);
  }
}

}  // namespace

SimplifyResult simplify_lit_mesh(const LitScene& lit, double tolerance) {
  const Mesh& mesh = lit.mesh;
  std::vector<std::vector<int>> by_polygon(lit.scene.polygons.size());
  for (std::size_t t = 0; t < mesh.triangle_count(); ++t) by_polygon[std::size_t(mesh.triangle_polygon[t])].push_back(int(t));
  double mean = 0;
  for (const Rgb& b : mesh.radiosity) mean += double(b.mean());
  Bound bound{tolerance, 0.01 * mean / std::max<std::size_t>(mesh.vertex_count(), 1)};
  const double tol = SceneTolerances::of(lit.scene).coincident;
  SimplifyResult out;
  out.triangles_before = mesh.triangle_count();
  Progress progress("simplify", by_polygon.size());
  for (std::size_t p = 0; p < by_polygon.size(); ++p, progress.advance()) {
    if (by_polygon[p].empty()) continue;
    PolygonMesh pm;
    const bool ok = build(mesh, by_polygon[p], pm);
    if (ok) {
      const auto& edges = p < lit.boundary_edges.size() ? lit.boundary_edges[p] : std::vector<std::array<Vec3, 2>>{};
      const auto& kinds = p < lit.boundary_edge_kinds.size() ? lit.boundary_edge_kinds[p] : std::vector<std::uint8_t>{};
      lock(pm, edges, kinds, tol);
      OpenMesh::Decimater::DecimaterT<PolyMesh> dec(pm.m);
      typename ModRadianceT<PolyMesh>::Handle h;
      dec.add(h);
      const Vec3& n = lit.scene.polygons[p].normal;
      dec.module(h).configure(bound, pm.b, {n.x, n.y, n.z});
      dec.initialize();
      dec.decimate();
      out.worst = std::max(out.worst, dec.module(h).worst());
      pm.m.garbage_collection();
    }
    append(mesh, by_polygon[p], ok ? &pm : nullptr, int(p), out.mesh);
  }
  progress.done();
  out.triangles_after = out.mesh.triangle_count();
  out.worst *= tolerance;
  log_info("simplify: {} triangles to {} ({:.1f} %), largest radiosity change {:.3g} of the value there", out.triangles_before,
           out.triangles_after, 100.0 * double(out.triangles_after) / double(std::max<std::size_t>(out.triangles_before, 1)),
           out.worst);
  return out;
}

}  // namespace penumbra
