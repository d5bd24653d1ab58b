// Interoperability: the lit-mesh PLY read by an independent
// reader, OpenMesh, with its custom per-vertex and per-face properties.
#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <gtest/gtest.h>

#include "io/ply.h"
#include "support/run.h"

namespace penumbra {
namespace {

using OMesh = OpenMesh::TriMesh_ArrayKernelT<>;

TEST(PlyInterop, OpenMeshReadsTheLitMesh) {
  Mesh m;
  for (int y = 0; y <= 4; ++y)
    for (int x = 0; x <= 4; ++x) {
      m.positions.push_back({x * 0.25, y * 0.25, 0.5});
      m.vertex_polygon.push_back(3);
      m.radiosity.push_back({float(x), float(y), 0.5f});
    }
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 4; ++x) {
      const int a = y * 5 + x;
      m.triangles.push_back({a, a + 1, a + 6});
      m.triangles.push_back({a, a + 6, a + 5});
      m.triangle_polygon.push_back(3);
      m.triangle_polygon.push_back(3);
    }
  test::TempDir dir;
  const std::string path = dir.file("lit.ply");
  const std::vector<int> obj_face{0, 0, 0, 17};
  write_ply(path, m, obj_face);

  OMesh om;
  om.request_vertex_colors();
  OpenMesh::IO::Options opt = OpenMesh::IO::Options::Custom | OpenMesh::IO::Options::VertexColor |
                              OpenMesh::IO::Options::Binary | OpenMesh::IO::Options::LSB;
  ASSERT_TRUE(OpenMesh::IO::read_mesh(om, path, opt));
  ASSERT_EQ(om.n_vertices(), m.vertex_count());
  ASSERT_EQ(om.n_faces(), m.triangle_count());
  OpenMesh::VPropHandleT<float> r, g;
  ASSERT_TRUE(om.get_property_handle(r, "radiosity_r"));
  ASSERT_TRUE(om.get_property_handle(g, "radiosity_g"));
  OpenMesh::FPropHandleT<int> poly;
  ASSERT_TRUE(om.get_property_handle(poly, "polygon"));
  for (auto vh : om.vertices()) {
    const auto p = om.point(vh);
    const std::size_t i = std::size_t(vh.idx());
    EXPECT_FLOAT_EQ(p[0], float(m.positions[i].x));
    EXPECT_FLOAT_EQ(p[1], float(m.positions[i].y));
    EXPECT_EQ(om.property(r, vh), m.radiosity[i].r);
    EXPECT_EQ(om.property(g, vh), m.radiosity[i].g);
  }
  for (auto fh : om.faces()) EXPECT_EQ(om.property(poly, fh), 17);
}

}  // namespace
}  // namespace penumbra
