// Tests of the OBJ/MTL loader and the camera file (scene/obj_loader.h,
// scene/camera.h): the shipped scenes, and one test per input error, each
// checking the exact FILE:LINE the error names.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <vector>

#include <unistd.h>

#include "geometry/polygon.h"
#include "scene/camera.h"
#include "scene/obj_loader.h"
#include "scene/scene.h"
#include "support/run.h"
#include "support/scene_builder.h"
#include "util/error.h"

#ifndef PENUMBRA_SOURCE_DIR
#define PENUMBRA_SOURCE_DIR "/work/main"
#endif

namespace penumbra {
namespace {

namespace fs = std::filesystem;

const std::string kScenes = std::string(PENUMBRA_SOURCE_DIR) + "/scenes";

using test::TempDir;

/// The InputError `f` throws, or nothing (and a test failure).
template <class F>
std::optional<InputError> input_error(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e;
  }
  ADD_FAILURE() << "no InputError thrown";
  return std::nullopt;
}

#define EXPECT_INPUT_ERROR(expr, file_, line_, fragment)                      \
  do {                                                                        \
    const auto err_ = input_error([&] { (void)(expr); });                     \
    ASSERT_TRUE(err_.has_value());                                            \
    EXPECT_EQ(err_->file(), (file_)) << err_->what();                         \
    EXPECT_EQ(err_->line(), (line_)) << err_->what();                         \
    EXPECT_NE(std::string(err_->message()).find(fragment), std::string::npos) \
        << "message: " << err_->what();                                       \
  } while (0)

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

bool near(const Vec3& a, const Vec3& b, double tol) { return length(a - b) <= tol; }

// A unit square in z = 0, counter-clockwise seen from +z, as OBJ text.
const char* kSquareVerts = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n";
const char* kGreyMtl = "newmtl grey\nKd 0.5 0.5 0.5\n";

// ---- the Cornell box ---------------------------------------------------------------

class CornellBox : public ::testing::Test {
 protected:
  void SetUp() override { scene = load_obj(kScenes + "/cornell_box.obj", {}, &warnings); }
  std::vector<int> polygons_of(int obj_face) const {
    std::vector<int> out;
    for (std::size_t i = 0; i < scene.polygons.size(); ++i)
      if (scene.polygons[i].obj_face == obj_face) out.push_back(int(i));
    return out;
  }
  Vec3 normal_of(int obj_face) const { return scene.polygons[std::size_t(polygons_of(obj_face)[0])].normal; }
  Scene scene;
  std::vector<std::string> warnings;
};

// Face order in cornell_box.obj.
constexpr int kFloor = 0, kCeilingFirst = 1, kLight = 5, kBack = 6, kGreen = 7, kRed = 8, kShortFirst = 9,
              kTallFirst = 14;

TEST_F(CornellBox, CountsFacesPolygonsLightsMaterials) {
  EXPECT_EQ(scene.obj_face_count, 19);    // floor, 4 ceiling, light, 3 walls, 2 x 5 block faces
  EXPECT_EQ(scene.polygons.size(), 20u);  // the red wall becomes 2 triangles
  ASSERT_EQ(scene.lights.size(), 1u);
  EXPECT_EQ(scene.polygons[std::size_t(scene.lights[0])].obj_face, kLight);
  ASSERT_EQ(scene.materials.size(), 4u);
  EXPECT_EQ(scene.path, kScenes + "/cornell_box.obj");
  for (std::size_t i = 1; i < scene.polygons.size(); ++i)
    EXPECT_LE(scene.polygons[i - 1].obj_face, scene.polygons[i].obj_face);
}

TEST_F(CornellBox, Materials) {
  const Material& light = scene.material_of(scene.lights[0]);
  EXPECT_EQ(light.name, "light");
  EXPECT_EQ(light.emission, Rgb(17, 12, 4));
  EXPECT_FLOAT_EQ(light.reflectance.r, 0.78f);
  const Material& red = scene.material_of(polygons_of(kRed)[0]);
  EXPECT_EQ(red.name, "red");
  EXPECT_EQ(red.reflectance, Rgb(0.63f, 0.065f, 0.05f));
  EXPECT_TRUE(red.emission.is_black());
  EXPECT_EQ(scene.material_of(polygons_of(kGreen)[0]).reflectance, Rgb(0.14f, 0.45f, 0.091f));
  EXPECT_EQ(scene.material_of(polygons_of(kFloor)[0]).reflectance, Rgb(0.725f, 0.71f, 0.68f));
}

TEST_F(CornellBox, RoomNormalsPointInward) {
  const double tol = 1e-12;  // axis-aligned faces: exact up to rounding
  EXPECT_TRUE(near(normal_of(kFloor), {0, 1, 0}, tol));
  for (int f = kCeilingFirst; f < kLight; ++f) EXPECT_TRUE(near(normal_of(f), {0, -1, 0}, tol));
  EXPECT_TRUE(near(normal_of(kLight), {0, -1, 0}, tol));
  EXPECT_TRUE(near(normal_of(kBack), {0, 0, -1}, tol));
  EXPECT_TRUE(near(normal_of(kGreen), {1, 0, 0}, tol));
  // The red wall leans by a few mm: its triangles point mostly along -x.
  for (int i : polygons_of(kRed)) EXPECT_LT(scene.polygons[std::size_t(i)].normal.x, -0.99);
}

TEST_F(CornellBox, BlockNormalsPointOutward) {
  for (int first : {kShortFirst, kTallFirst}) {
    Vec3 center;
    for (int f = first; f < first + 5; ++f) center += scene.polygons[std::size_t(polygons_of(f)[0])].centroid;
    center = center / 5.0;
    EXPECT_TRUE(near(normal_of(first), {0, 1, 0}, 1e-12));  // the top
    for (int f = first; f < first + 5; ++f) {
      const ScenePolygon& p = scene.polygons[std::size_t(polygons_of(f)[0])];
      EXPECT_GT(dot(p.normal, p.centroid - center), 0) << "block face " << f;
    }
  }
}

TEST_F(CornellBox, AreasOfFloorAndLight) {
  double floor = 0;
  for (const ScenePolygon& p : scene.polygons)
    if (p.normal.y > 0.999 && std::abs(p.centroid.y) < 1e-9) floor += p.area;
  EXPECT_NEAR(floor, 559.2 * (552.8 + 549.6) / 2, 1e-6);  // a trapezoid, mm^2
  EXPECT_NEAR(scene.polygons[std::size_t(scene.lights[0])].area, 130.0 * 105.0, 1e-9);
  double ceiling = 0;
  for (int f = kCeilingFirst; f < kLight; ++f) ceiling += scene.polygons[std::size_t(polygons_of(f)[0])].area;
  EXPECT_NEAR(ceiling, 556.0 * 559.2 - 130.0 * 105.0, 1e-6);
}

TEST_F(CornellBox, RedWallIsSplitWithOneWarning) {
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_TRUE(contains(warnings[0], kScenes + "/cornell_box.obj:"));
  EXPECT_TRUE(contains(warnings[0], "face is non-planar by"));
  EXPECT_TRUE(contains(warnings[0], "split into 2 triangles"));
  const std::vector<int> red = polygons_of(kRed);
  ASSERT_EQ(red.size(), 2u);
  double area = 0;
  for (int i : red) {
    EXPECT_EQ(scene.polygons[std::size_t(i)].vertices.size(), 3u);
    EXPECT_EQ(scene.polygons[std::size_t(i)].line, scene.polygons[std::size_t(red[0])].line);
    area += scene.polygons[std::size_t(i)].area;
  }
  EXPECT_NEAR(area, 559.2 * 548.8, 0.01 * 559.2 * 548.8);
  // The published quad is off its plane by 0.8 mm, 0.1% of its 783 mm size:
  // far above the planarity tolerance, far below the 2% split limit.
  const std::vector<Vec3> quad{{552.8, 0, 0}, {549.6, 0, 559.2}, {556, 548.8, 559.2}, {556, 548.8, 0}};
  const double deviation = planarity_deviation(quad);
  EXPECT_NEAR(deviation, 0.79997, 1e-4);
  EXPECT_GT(deviation, SceneTolerances::of(scene).planarity);
  EXPECT_LT(deviation, 0.002 * distance(quad[0], quad[2]));
}

TEST_F(CornellBox, CameraBesideIt) {
  const auto cam_path = camera_beside(kScenes + "/cornell_box.obj");
  ASSERT_TRUE(cam_path.has_value());
  EXPECT_EQ(*cam_path, kScenes + "/cornell_box.camera.json");
  const CameraSpec cam = load_camera(*cam_path);
  EXPECT_EQ(cam.eye, Vec3(278, 273, -800));
  EXPECT_EQ(cam.look_at, Vec3(278, 273, 0));
  EXPECT_EQ(cam.up, Vec3(0, 1, 0));
  // Published: focal length 0.035, film 0.025 x 0.025.
  EXPECT_NEAR(cam.fov_y_deg, 2 * std::atan(0.0125 / 0.035) * 180 / kPi, 1e-4);
  EXPECT_EQ(cam.width, 512);
  EXPECT_EQ(cam.height, 512);
}

// ---- the furnace box --------------------------------------------------------------

TEST(ClosedBox, LoadsWithInwardNormals) {
  std::vector<std::string> warnings;
  const Scene scene = load_obj(kScenes + "/analytic/closed_box.obj", {}, &warnings);
  EXPECT_TRUE(warnings.empty());
  ASSERT_EQ(scene.polygons.size(), 6u);
  EXPECT_EQ(scene.lights.size(), 6u);
  ASSERT_EQ(scene.materials.size(), 1u);
  EXPECT_EQ(scene.materials[0].name, "furnace");
  EXPECT_NEAR(scene.materials[0].emitted_radiosity().r, 1.0, 1e-6);
  EXPECT_FLOAT_EQ(scene.materials[0].reflectance.g, 0.5f);
  double area = 0;
  for (const ScenePolygon& p : scene.polygons) {
    EXPECT_GT(dot(p.normal, Vec3(0.5, 0.5, 0.5) - p.centroid), 0.49);
    area += p.area;
  }
  EXPECT_NEAR(area, 6.0, 1e-12);
  const auto cam = camera_beside(kScenes + "/analytic/closed_box.obj");
  ASSERT_TRUE(cam.has_value());
  const CameraSpec c = load_camera(*cam);
  for (int i = 0; i < 3; ++i) EXPECT_TRUE(c.eye[i] > 0 && c.eye[i] < 1);
}

// ---- closed surfaces ---------------------------------------------------------------

TEST(ClosedSurfaces, SolidsAreClosedAndAnythingWithAHoleCrackOrFlipIsNot) {
  test::SceneBuilder b;
  const int m = b.material("m", {0.5f, 0.5f, 0.5f});
  b.box({0, 0, 0}, {1, 1, 1}, m);                                // 0-5: closed
  b.box({2, 0, 0}, {3, 1, 1}, m, false, /*bottom=*/false);       // 6-10: open at the bottom
  for (const auto& t : test::uv_sphere({5, 0, 0}, 1, 6, 8)) b.polygon(t, m);  // 11-90: closed
  b.quad({7, 0, 0}, {8, 0, 0}, {8, 1, 0}, {7, 1, 0}, m);         // 91: a lone quad
  b.box({9, 0, 0}, {10, 1, 1}, m, /*inward=*/true);               // 92-97: closed, facing in
  Scene s = b.build();
  auto closed = [&](std::size_t first, std::size_t last) {
    for (std::size_t p = first; p <= last; ++p)
      if (s.closed_bounds[p].empty()) return false;
    return true;
  };
  auto open = [&](std::size_t first, std::size_t last) {
    for (std::size_t p = first; p <= last; ++p)
      if (!s.closed_bounds[p].empty()) return false;
    return true;
  };
  ASSERT_EQ(s.polygons.size(), 98u);
  EXPECT_TRUE(closed(0, 5));
  EXPECT_NEAR(s.closed_bounds[0].hi.x, 1, 0);
  EXPECT_TRUE(open(6, 10));
  EXPECT_TRUE(closed(11, 90));
  EXPECT_NEAR(s.closed_bounds[11].lo.x, 4, 1e-12);
  EXPECT_TRUE(open(91, 91));
  EXPECT_TRUE(closed(92, 97));
  // A face turned over: its edges run the same way as its neighbours'.
  std::reverse(s.polygons[0].vertices.begin(), s.polygons[0].vertices.end());
  // A face split in two across its middle: a T-junction on two sides.
  const std::vector<Vec3> top = s.polygons[92].vertices;
  s.polygons[92].vertices = {top[0], top[1], (top[1] + top[2]) * 0.5, (top[3] + top[0]) * 0.5};
  s.polygons.push_back(s.polygons[92]);
  s.polygons.back().vertices = {(top[3] + top[0]) * 0.5, (top[1] + top[2]) * 0.5, top[2], top[3]};
  for (ScenePolygon& p : s.polygons) p.update_geometry();
  s.finalize();
  EXPECT_TRUE(open(0, 5));
  EXPECT_TRUE(open(92, 98));
  EXPECT_TRUE(closed(11, 90));
}

// ---- loader behaviour on small files -----------------------------------------------

TEST(ObjLoader, PolygonWithFiveVerticesStaysOnePolygon) {
  TempDir d;
  d.write("s.mtl", kGreyMtl);
  const std::string obj = d.write("s.obj",
                                  "mtllib s.mtl\nusemtl grey\n"
                                  "v 0 0 0\nv 2 0 0\nv 3 1 0\nv 1 2 0\nv -1 1 0\n"
                                  "f 1 2 3 4 5\n");
  const Scene s = load_obj(obj);
  ASSERT_EQ(s.polygons.size(), 1u);
  EXPECT_EQ(s.polygons[0].vertices.size(), 5u);
  EXPECT_EQ(s.polygons[0].line, 8);
  EXPECT_TRUE(near(s.polygons[0].normal, {0, 0, 1}, 1e-12));
}

/// The floor (line 7) and whatever else `more` adds, in grey.
std::string floor_with(const std::string& more) {
  return "mtllib s.mtl\nusemtl grey\n"
         "v 0 0 0\nv 4 0 0\nv 4 4 0\nv 0 4 0\n"
         "f 1 2 3 4\n" +
         more;
}

double area_of_face(const Scene& s, int obj_face) {
  double a = 0;
  for (const ScenePolygon& p : s.polygons) a += p.obj_face == obj_face ? p.area : 0.0;
  return a;
}

TEST(ObjLoader, ACoplanarRugCoversTheFloorUnderIt) {
  // A 2 x 1 rug lying on a 4 x 4 floor, both facing up: the floor keeps only
  // what the rug does not cover (14 m^2, in convex pieces that tile it); a
  // second rug overlapping the first covers only more floor; warned once.
  TempDir d;
  d.write("s.mtl", kGreyMtl);
  const std::string obj = d.write(
      "s.obj", floor_with("v 1 1 0\nv 3 1 0\nv 3 2 0\nv 1 2 0\nf 5 6 7 8\n"
                          "v 2.5 1.5 0\nv 3.5 1.5 0\nv 3.5 2.5 0\nv 2.5 2.5 0\nf 9 10 11 12\n"));
  std::vector<std::string> warnings;
  const Scene s = load_obj(obj, {}, &warnings);
  EXPECT_NEAR(area_of_face(s, 0), 16 - 2 - 0.75, 1e-12) << "the floor minus both rugs (they overlap by 0.25)";
  EXPECT_NEAR(area_of_face(s, 1), 2 - 0.25, 1e-12) << "the larger rug minus the smaller on it";
  EXPECT_NEAR(area_of_face(s, 2), 1, 1e-12);
  for (const ScenePolygon& p : s.polygons) {
    EXPECT_TRUE(near(p.normal, {0, 0, 1}, 1e-12));
    EXPECT_GE(p.vertices.size(), 3u);
    for (std::size_t i = 0; i < p.vertices.size(); ++i)
      EXPECT_GT(distance(p.vertices[i], p.vertices[(i + 1) % p.vertices.size()]), 1e-9) << "no repeated vertex";
  }
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_NE(warnings[0].find("covers part of the face at line 7"), std::string::npos) << warnings[0];
  EXPECT_NE(warnings[0].find("3 such overlaps"), std::string::npos) << warnings[0];
}

TEST(ObjLoader, TouchingOppositeOrDuplicatedCoplanarFaces) {
  TempDir d;
  d.write("s.mtl", kGreyMtl);
  // A tile beside the floor sharing its edge, and a face under the floor
  // facing down: nothing covers anything.
  std::vector<std::string> warnings;
  const Scene side = load_obj(
      d.write("a.obj", floor_with("v 4 0 0\nv 6 0 0\nv 6 4 0\nv 4 4 0\nf 5 6 7 8\n"
                                  "v 1 1 0\nv 3 1 0\nv 3 3 0\nv 1 3 0\nf 12 11 10 9\n")),
      {}, &warnings);
  EXPECT_EQ(side.polygons.size(), 3u);
  EXPECT_TRUE(warnings.empty());
  // The floor twice: the later copy lies on top, the earlier is covered whole.
  const Scene twice = load_obj(d.write("b.obj", floor_with("f 1 2 3 4\n")), {}, &warnings);
  ASSERT_EQ(twice.polygons.size(), 1u);
  EXPECT_EQ(twice.polygons[0].obj_face, 1);
  EXPECT_EQ(warnings.size(), 1u);
}

TEST(ObjLoader, ConsecutiveDuplicateVerticesAreRemoved) {
  TempDir d;
  d.write("s.mtl", kGreyMtl);
  const std::string obj = d.write(
      "s.obj", std::string("mtllib s.mtl\nusemtl grey\n") + kSquareVerts + "v 0 0 0\nf 1 2 2 3 4 5\n");
  const Scene s = load_obj(obj);
  ASSERT_EQ(s.polygons.size(), 1u);
  EXPECT_EQ(s.polygons[0].vertices.size(), 4u);  // 2 repeated, 5 == 1 at the wrap-around
  EXPECT_NEAR(s.polygons[0].area, 1.0, 1e-12);
}

TEST(ObjLoader, FaceWithoutMaterialGetsDefaultGreyAndOneWarning) {
  TempDir d;
  const std::string obj = d.write("s.obj", std::string(kSquareVerts) + "f 1 2 3\nf 1 3 4\n");
  std::vector<std::string> warnings;
  const Scene s = load_obj(obj, {}, &warnings);
  ASSERT_EQ(s.polygons.size(), 2u);
  ASSERT_EQ(s.materials.size(), 1u);
  EXPECT_EQ(s.materials[0].reflectance, Rgb(0.5f));
  EXPECT_TRUE(s.materials[0].emission.is_black());
  EXPECT_EQ(s.polygons[0].material, 0);
  EXPECT_EQ(s.polygons[1].material, 0);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_TRUE(contains(warnings[0], obj + ":5:")) << warnings[0];
  EXPECT_TRUE(contains(warnings[0], "no material")) << warnings[0];
}

TEST(ObjLoader, DefaultMaterialComesAfterTheNamedOnes) {
  TempDir d;
  d.write("s.mtl", kGreyMtl);
  const std::string obj =
      d.write("s.obj", std::string("mtllib s.mtl\n") + kSquareVerts + "f 1 2 3\nusemtl grey\nf 1 3 4\n");
  std::vector<std::string> warnings;
  const Scene s = load_obj(obj, {}, &warnings);
  ASSERT_EQ(s.materials.size(), 2u);
  EXPECT_EQ(s.polygons[0].material, 1);
  EXPECT_EQ(s.polygons[1].material, 0);
  EXPECT_EQ(s.material_of(1).name, "grey");
}

TEST(ObjLoader, ZeroAreaFaceIsSkippedAndFaceIndicesCountIt) {
  TempDir d;
  d.write("s.mtl", kGreyMtl);
  const std::string obj = d.write("s.obj", std::string("mtllib s.mtl\nusemtl grey\n") + kSquareVerts +
                                               "v 2 0 0\n"
                                               "f 1 2 3 4\n"    // line 8: face 0
                                               "f 1 2 5\n"      // line 9: face 1, collinear
                                               "f 4 3 2 1\n");  // line 10: face 2 (the back)
  std::vector<std::string> warnings;
  const Scene s = load_obj(obj, {}, &warnings);
  EXPECT_EQ(s.obj_face_count, 3);
  ASSERT_EQ(s.polygons.size(), 2u);
  EXPECT_EQ(s.polygons[0].obj_face, 0);
  EXPECT_EQ(s.polygons[1].obj_face, 2);
  EXPECT_EQ(s.polygons[1].line, 10);
  EXPECT_TRUE(near(s.polygons[1].normal, {0, 0, -1}, 1e-12));
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_TRUE(contains(warnings[0], obj + ":9:")) << warnings[0];
  EXPECT_TRUE(contains(warnings[0], "zero area")) << warnings[0];
}

TEST(ObjLoader, SlightlyNonPlanarFaceIsSplitIntoTriangles) {
  TempDir d;
  d.write("s.mtl", kGreyMtl);
  // One corner lifted by 0.004: deviation 0.001, 0.07% of the 1.41 diagonal.
  const std::string obj = d.write("s.obj",
                                  "mtllib s.mtl\nusemtl grey\n"
                                  "v 0 0 0\nv 1 0 0\nv 1 1 0.004\nv 0 1 0\nf 1 2 3 4\n");
  std::vector<std::string> warnings;
  const Scene s = load_obj(obj, {}, &warnings);
  ASSERT_EQ(s.polygons.size(), 2u);
  for (const ScenePolygon& p : s.polygons) {
    EXPECT_EQ(p.vertices.size(), 3u);
    EXPECT_EQ(p.obj_face, 0);
    EXPECT_EQ(p.line, 7);
    EXPECT_GT(p.normal.z, 0.99);
  }
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_TRUE(contains(warnings[0], obj + ":7: face is non-planar by 0.001 (")) << warnings[0];
  EXPECT_TRUE(contains(warnings[0], "split into 2 triangles")) << warnings[0];
}

TEST(ObjLoader, LinesAndObjectsKeepFaceNumbering) {
  TempDir d;
  d.write("s.mtl", "# comment\nnewmtl a\nKd 0.1 0.2 0.3\nnewmtl b\nKd 0.4 0.5 0.6\nKe 1 2 3\n");
  const std::string obj = d.write("s.obj", std::string("mtllib s.mtl\r\n") + "o one\r\n" + kSquareVerts +
                                               "usemtl a\r\nf 1 2 3\r\n"
                                               "g two\r\nusemtl b\r\nf 1 3 4\r\n");
  const Scene s = load_obj(obj);
  ASSERT_EQ(s.polygons.size(), 2u);
  EXPECT_EQ(s.polygons[0].line, 8);
  EXPECT_EQ(s.polygons[1].line, 11);
  EXPECT_EQ(s.material_of(0).name, "a");
  EXPECT_EQ(s.material_of(1).name, "b");
  EXPECT_EQ(s.material_of(1).emission, Rgb(1, 2, 3));
  ASSERT_EQ(s.lights.size(), 1u);
  EXPECT_EQ(s.lights[0], 1);
}

// ---- loader errors ------------------------------------------------------------------

TEST(ObjLoaderErrors, MissingObj) {
  TempDir d;
  const std::string obj = d.file("absent.obj");
  EXPECT_INPUT_ERROR(load_obj(obj), obj, 0, "cannot read");
}

TEST(ObjLoaderErrors, MissingMtl) {
  TempDir d;
  const std::string obj =
      d.write("s.obj", std::string("# scene\nmtllib nope.mtl\n") + kSquareVerts + "f 1 2 3\n");
  EXPECT_INPUT_ERROR(load_obj(obj), obj, 2, "material library 'nope.mtl' not found");
}

TEST(ObjLoaderErrors, UndefinedMaterial) {
  TempDir d;
  d.write("s.mtl", kGreyMtl);
  const std::string obj =
      d.write("s.obj", std::string("mtllib s.mtl\n") + kSquareVerts + "usemtl gray\nf 1 2 3\n");
  EXPECT_INPUT_ERROR(load_obj(obj), obj, 6, "usemtl 'gray'");
}

TEST(ObjLoaderErrors, NanVertex) {
  TempDir d;
  const std::string obj = d.write("s.obj", "v 0 0 0\nv 1 0 0\nv 1 nan 0\nf 1 2 3\n");
  EXPECT_INPUT_ERROR(load_obj(obj), obj, 3, "vertex 3 has a non-finite y coordinate");
}

TEST(ObjLoaderErrors, InfiniteVertex) {
  TempDir d;
  const std::string obj = d.write("s.obj", "v 0 0 0\nv 1e999 0 0\nv 1 1 0\nf 1 2 3\n");
  EXPECT_INPUT_ERROR(load_obj(obj), obj, 2, "non-finite x coordinate");
}

TEST(ObjLoaderErrors, FaceWithTwoIndices) {
  TempDir d;
  const std::string obj = d.write("s.obj", std::string(kSquareVerts) + "f 1 2 3\nf 1 2\n");
  EXPECT_INPUT_ERROR(load_obj(obj), obj, 6, "at least 3 distinct vertices");
}

TEST(ObjLoaderErrors, FaceWithTwoDistinctVertices) {
  TempDir d;
  // Vertex 5 is vertex 1 again: three indices, two distinct positions.
  const std::string obj = d.write("s.obj", std::string(kSquareVerts) + "v 0 0 0\nf 1 2 3 4\nf 1 2 5\n");
  EXPECT_INPUT_ERROR(load_obj(obj), obj, 7, "only 2 distinct vertices");
}

TEST(ObjLoaderErrors, FaceIndexOutOfRange) {
  TempDir d;
  const std::string obj = d.write("s.obj", std::string(kSquareVerts) + "f 1 2 9\n");
  EXPECT_INPUT_ERROR(load_obj(obj), obj, 5, "vertex 9");
}

TEST(ObjLoaderErrors, NoFaces) {
  TempDir d;
  const std::string obj = d.write("s.obj", kSquareVerts);
  EXPECT_INPUT_ERROR(load_obj(obj), obj, 0, "no faces");
}

TEST(ObjLoaderErrors, NonPlanarBeyondTolerance) {
  TempDir d;
  // Corner lifted by 0.5: deviation 0.25/|(-0.5,-0.5,2)| = 0.1179, 7.86% of the 1.5 diagonal.
  const std::string obj = d.write("s.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0.5\nv 0 1 0\nf 1 2 3 4\n");
  EXPECT_INPUT_ERROR(load_obj(obj), obj, 5, "face is non-planar by 0.1179 (7.86% of its size");
}

TEST(ObjLoaderErrors, NonPlanarLimitIsAnOption) {
  TempDir d;
  const std::string obj = d.write("s.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0.004\nv 0 1 0\nf 1 2 3 4\n");
  LoadOptions strict;
  strict.max_nonplanar_fraction = 0.0001;
  EXPECT_INPUT_ERROR(load_obj(obj, strict), obj, 5, "non-planar");
}

TEST(ObjLoaderErrors, ReflectanceOfOne) {
  TempDir d;
  const std::string mtl = d.write("s.mtl", "newmtl a\nKd 0.5 0.5 0.5\n\nnewmtl b\nKd 0.2 1 0.2\n");
  const std::string obj =
      d.write("s.obj", std::string("mtllib s.mtl\nusemtl b\n") + kSquareVerts + "f 1 2 3\n");
  EXPECT_INPUT_ERROR(load_obj(obj), mtl, 5, "Kd of material 'b' is 1 in the green channel");
}

TEST(ObjLoaderErrors, NegativeReflectance) {
  TempDir d;
  const std::string mtl = d.write("s.mtl", "newmtl a\nKe 0 0 0\nKd 0.5 0.5 -0.25\n");
  const std::string obj =
      d.write("s.obj", std::string("mtllib s.mtl\nusemtl a\n") + kSquareVerts + "f 1 2 3\n");
  EXPECT_INPUT_ERROR(load_obj(obj), mtl, 3, "in the blue channel, 0.25 below the allowed [0, 1)");
}

TEST(ObjLoaderErrors, NegativeEmission) {
  TempDir d;
  const std::string mtl = d.write("s.mtl", "newmtl lamp\nKd 0.5 0.5 0.5\nKe 1 -2 1\n");
  const std::string obj =
      d.write("s.obj", std::string("mtllib s.mtl\nusemtl lamp\n") + kSquareVerts + "f 1 2 3\n");
  EXPECT_INPUT_ERROR(load_obj(obj), mtl, 3, "Ke of material 'lamp' is -2 in the green channel");
}

TEST(ObjLoaderErrors, NonFiniteEmission) {
  TempDir d;
  const std::string mtl = d.write("s.mtl", "newmtl lamp\nKe 1 1 nan\n");
  const std::string obj =
      d.write("s.obj", std::string("mtllib s.mtl\nusemtl lamp\n") + kSquareVerts + "f 1 2 3\n");
  EXPECT_INPUT_ERROR(load_obj(obj), mtl, 2, "nan in the blue channel: emitted radiance must be finite");
}

// ---- camera -----------------------------------------------------------------------

const std::string kCamPath = "cam.json";

TEST(Camera, ParsesAllFields) {
  const CameraSpec c = parse_camera(R"({"eye":[1,2,3],"look_at":[0,0,0],"up":[0,0,1],
      "fov_y_deg":30.5,"width":640,"height":480})",
                                    kCamPath);
  EXPECT_EQ(c.eye, Vec3(1, 2, 3));
  EXPECT_EQ(c.look_at, Vec3(0, 0, 0));
  EXPECT_EQ(c.up, Vec3(0, 0, 1));
  EXPECT_EQ(c.fov_y_deg, 30.5);
  EXPECT_EQ(c.width, 640);
  EXPECT_EQ(c.height, 480);
}

TEST(Camera, SizeDefaultsTo512) {
  const CameraSpec c =
      parse_camera(R"({"eye":[0,0,5],"look_at":[0,0,0],"up":[0,1,0],"fov_y_deg":45})", kCamPath);
  EXPECT_EQ(c.width, 512);
  EXPECT_EQ(c.height, 512);
}

TEST(CameraErrors, MalformedJson) {
  EXPECT_INPUT_ERROR(parse_camera("{\n  \"eye\": [0, 0, 5],\n  \"look_at\": [0, 0,, 0]\n}", kCamPath),
                     kCamPath, 3, "malformed JSON at column 20");
  EXPECT_INPUT_ERROR(parse_camera("{\"eye\": [0, 0, 5]", kCamPath), kCamPath, 1, "malformed JSON");
  EXPECT_INPUT_ERROR(parse_camera("{\n\"eye\": [1e999, 0, 5]}", kCamPath), kCamPath, 2, "malformed JSON");
}

TEST(CameraErrors, NotAnObject) {
  EXPECT_INPUT_ERROR(parse_camera("[1, 2]", kCamPath), kCamPath, 0, "expected a JSON object");
}

TEST(CameraErrors, MissingKey) {
  EXPECT_INPUT_ERROR(parse_camera(R"({"eye":[0,0,5],"look_at":[0,0,0],"fov_y_deg":45})", kCamPath), kCamPath,
                     0, "missing key \"up\"");
}

TEST(CameraErrors, WrongTypes) {
  const std::string rest = "\"look_at\":[0,0,0],\n\"up\":[0,1,0],\n\"fov_y_deg\":45";
  EXPECT_INPUT_ERROR(parse_camera("{\n\"eye\":[0,5],\n" + rest + "}", kCamPath), kCamPath, 2,
                     "\"eye\" must be an array of 3 finite numbers");
  EXPECT_INPUT_ERROR(parse_camera("{\n\"eye\":[0,\"5\",1],\n" + rest + "}", kCamPath), kCamPath, 2,
                     "\"eye\" must be an array of 3 finite numbers");
  EXPECT_INPUT_ERROR(parse_camera("{\"eye\":[0,0,5],\n" + rest + ",\n\"width\":12.5}", kCamPath), kCamPath, 5,
                     "\"width\" must be an integer");
  EXPECT_INPUT_ERROR(parse_camera("{\"eye\":[0,0,5],\n" + rest + ",\n\"height\":\"big\"}", kCamPath),
                     kCamPath, 5, "\"height\" must be an integer");
}

TEST(CameraErrors, OutOfRange) {
  const std::string base = "{\"eye\":[0,0,5],\"look_at\":[0,0,0],\"up\":[0,1,0],\n";
  EXPECT_INPUT_ERROR(parse_camera(base + "\"fov_y_deg\":180}", kCamPath), kCamPath, 2,
                     "must be in (0, 180) degrees");
  EXPECT_INPUT_ERROR(parse_camera(base + "\"fov_y_deg\":0}", kCamPath), kCamPath, 2, "(0, 180)");
  EXPECT_INPUT_ERROR(parse_camera(base + "\"fov_y_deg\":45,\n\"width\":0}", kCamPath), kCamPath, 3,
                     "\"width\" is 0");
  EXPECT_INPUT_ERROR(parse_camera(base + "\"fov_y_deg\":45,\n\"height\":16385}", kCamPath), kCamPath, 3,
                     "[1, 16384]");
  const CameraSpec big = parse_camera(base + "\"fov_y_deg\":45,\"width\":16384}", kCamPath);
  EXPECT_EQ(big.width, 16384);
}

TEST(CameraErrors, DegenerateView) {
  EXPECT_INPUT_ERROR(parse_camera("{\"eye\":[1,2,3],\n\"look_at\":[1,2,3],\"up\":[0,1,0],"
                                  "\"fov_y_deg\":45}",
                                  kCamPath),
                     kCamPath, 2, "same point");
  EXPECT_INPUT_ERROR(parse_camera("{\"eye\":[0,0,0],\"look_at\":[0,5,0],\n\"up\":[0,2,0],"
                                  "\"fov_y_deg\":45}",
                                  kCamPath),
                     kCamPath, 2, "parallel to the view direction");
  EXPECT_INPUT_ERROR(parse_camera("{\"eye\":[0,0,0],\"look_at\":[0,5,0],\n\n\"up\":[0,0,0],"
                                  "\"fov_y_deg\":45}",
                                  kCamPath),
                     kCamPath, 3, "zero vector");
}

TEST(CameraErrors, MissingFile) {
  TempDir d;
  const std::string p = d.file("absent.camera.json");
  EXPECT_INPUT_ERROR(load_camera(p), p, 0, "cannot read camera file");
}

TEST(Camera, BesideScene) {
  TempDir d;
  EXPECT_FALSE(camera_beside(d.file("room.obj")).has_value());
  const std::string cam =
      d.write("room.camera.json", R"({"eye":[0,0,5],"look_at":[0,0,0],"up":[0,1,0],"fov_y_deg":45})");
  EXPECT_EQ(camera_beside(d.file("room.obj")), cam);
  EXPECT_EQ(camera_beside(d.file("room.ply")), cam);  // re-render of a lit mesh
  EXPECT_EQ(load_camera(cam).fov_y_deg, 45);
}

}  // namespace
}  // namespace penumbra
