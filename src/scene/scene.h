// The parsed scene: planar polygons with materials, straight from OBJ + MTL.
// Nothing here is built for queries yet (see visibility/ and meshing/).
#pragma once

#include <string>
#include <vector>

#include "geometry/color.h"
#include "geometry/polygon.h"
#include "geometry/vec.h"

namespace penumbra {

constexpr double kPi = 3.14159265358979323846;

struct Material {
  std::string name;
  Rgb reflectance;  // MTL Kd: diffuse reflectance rho, each channel in [0, 1)
  Rgb emission;     // MTL Ke: emitted radiance L_e (W / m^2 / sr)
  bool emissive() const { return emission.max() > 0; }
  /// Emitted radiosity E = pi * L_e (W / m^2) of a Lambertian emitter.
  RgbD emitted_radiosity() const { return to_double(emission) * kPi; }
};

struct ScenePolygon {
  std::vector<Vec3> vertices;  // planar, counter-clockwise seen from the front
  Vec3 normal;                 // unit, right-hand
  Plane plane;
  double area = 0;
  Vec3 centroid;
  Bounds3 bounds;
  int material = 0;
  int obj_face = 0;  // 0-based index of the OBJ face it came from (PLY `polygon`)
  int line = 0;      // line of the face in the OBJ file, for messages

  /// Fills normal, plane, area, centroid and bounds from the vertices.
  void update_geometry();
};

struct Scene {
  std::string path;                    // the OBJ it was read from
  std::vector<ScenePolygon> polygons;
  std::vector<Material> materials;
  std::vector<int> lights;             // indices of emissive polygons
  Bounds3 bounds;
  int obj_face_count = 0;              // faces in the OBJ, including skipped ones
  /// Per polygon, the bounding box of the closed surface it belongs to,
  /// empty when it belongs to none (closed_surfaces): from a point outside
  /// that box, the polygon seen from behind casts no shadow that the
  /// surface's front faces do not cast already.
  std::vector<Bounds3> closed_bounds;

  const Material& material_of(int polygon) const {
    return materials[std::size_t(polygons[std::size_t(polygon)].material)];
  }
  /// Length of the bounding box diagonal: the scene's size, which every
  /// geometric tolerance is scaled by.
  double size() const { return length(bounds.diagonal()); }
  /// Recomputes bounds, lights and closed_bounds after polygons were added or
  /// changed, resolving coplanar overlaps first (remove_covered_parts, which
  /// warns into `warnings` too when given).
  void finalize(std::vector<std::string>* warnings = nullptr);
};

/// Tolerances derived from the scene's size and coordinate magnitude.
struct SceneTolerances {
  double length = 0;     // distances below this are "the same point"
  double planarity = 0;  // faces farther than this from their plane are non-planar
  /// Points meant to coincide in an OBJ file: exporters write 6-7
  /// significant digits, so such points may differ by ~1e-7 of the scene;
  /// `length` is the floor. Conforming and welding use it.
  double coincident = 0;
  /// A vertex copy on a D0 edge is evaluated this far (1e-7 of the scene)
  /// inside its own side, so each copy gets the limit from that side. It
  /// moves a smooth value by a relative O(1e-7), far below every tolerance
  /// of the pipeline, and it is far above the rounding of the coordinates.
  double side_offset = 0;
  static SceneTolerances of(const Scene& scene);
};

/// Coplanar polygons facing the same way that overlap (a rug on a floor, a
/// decal, a face duplicated in the file) would both be lit over the overlap
/// and both reflect it: the smaller lies on top (the later one when equal),
/// and the larger is replaced by the convex pieces of it that nothing
/// covers (same face, line and material; none when it is covered whole).
/// Polygons that only touch along an edge are left as they are. Warns once
/// (into `warnings` too, when given); returns the overlaps resolved.
std::size_t remove_covered_parts(Scene& scene, std::vector<std::string>* warnings = nullptr);

/// Per polygon, the bounding box of the closed, consistently oriented
/// surface it belongs to (empty for none): polygons joined along shared
/// edges (vertices at bitwise equal positions, -0 as +0) where every edge of every
/// polygon of the group is run through once in each direction, by itself
/// and one neighbour. A ray from a point outside such a solid that passes
/// through it crosses one of its faces from the front and one from behind
/// (Crow 1977, "Shadow algorithms for computer graphics", SIGGRAPH '77: the
/// silhouette of a closed object is that of its front faces), so that
/// point's shadows need only the faces it sees from the front; outside the
/// box is outside the solid. A hole, a crack, a T-junction or an edge shared
/// by three faces leaves the group open.
std::vector<Bounds3> closed_surfaces(const Scene& scene);

}  // namespace penumbra
