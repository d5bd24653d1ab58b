// Regressions from fuzzing the input readers (tools/fuzz.sh, tools/fuzz/):
// each input here once crashed, threw something other than an InputError or
// loaded into a scene or camera holding Inf or NaN. Now every one must be a
// clean InputError naming the file and line, or load into finite values.
// The inputs are the fuzzer's, minimised by hand; "found by" says how.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <string>

#include "render/camera.h"
#include "scene/camera.h"
#include "scene/obj_loader.h"
#include "support/run.h"
#include "util/error.h"

namespace penumbra {
namespace {

using test::TempDir;

/// `load` throws an InputError naming `file` and `line` whose message holds `fragment`.
void expect_input_error(const std::function<void()>& load, const std::string& file, int line,
                        const std::string& fragment) {
  try {
    load();
    ADD_FAILURE() << "no error; wanted " << file << ":" << line << ": ..." << fragment;
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), file) << e.what();
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_NE(e.message().find(fragment), std::string::npos) << e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "not an InputError: " << e.what();
  }
}

const char* kMtl = "newmtl white\nKd 0.5 0.5 0.5\nnewmtl light\nKd 0 0 0\nKe 5 5 5\n";
const char* kVerts = "v 0 0 0\nv 1 0 0\nv 1 0 1\nv 0 0 1\n";  // lines 2-5 after an mtllib line

std::string obj_with(const std::string& faces) {
  return std::string("mtllib scene.mtl\n") + kVerts + "usemtl white\n" + faces;
}

// ---- OBJ --------------------------------------------------------------------------

// Found by fuzz_obj: "mtllib " followed by NUL bytes and a name. The path
// ended at the first NUL, so it named the folder; std::ifstream opened it and
// its stream buffer threw std::ios_base::failure ("basic_filebuf::underflow
// error reading the file: Is a directory") past the loader. Fixed in
// obj_loader.cpp (a NUL byte is refused: tinyobjloader ends a line there) and
// util/text_file.cpp (files are read with open/read; a folder is EISDIR).
TEST(FuzzRegression, MtllibWithNulBytesNamingTheFolder) {
  TempDir d;
  d.write("scene.mtl", kMtl);
  const std::string obj =
      d.write("scene.obj", std::string("mtllib \0\0\0scene.mtl\n", 20) + kVerts + "usemtl white\nf 1 4 3 2\n");
  expect_input_error([&] { load_obj(obj); }, obj, 1, "NUL byte at column 8");
}

// Found by fuzz_obj in CI's smoke run: a face index above 2^31 / 3 overflowed
// int in 3 * index while the scene's bounds were taken over the used
// vertices (undefined behaviour, which UBSan shows: `tools/fuzz.sh --replay obj`
// on tests/fuzz_corpus/obj/face_index_overflow.obj), before the face check could refuse it.
TEST(FuzzRegression, FaceIndexWhoseTripleOverflowsInt) {
  TempDir d;
  d.write("scene.mtl", kMtl);
  const std::string obj = d.write("scene.obj", obj_with("f 1214748368 4 3 2\n"));
  expect_input_error([&] { load_obj(obj); }, obj, 7, "face refers to vertex 1214748368, outside the 4 vertices");
}

TEST(FuzzRegression, NulByteInAFaceLine) {
  TempDir d;
  d.write("scene.mtl", kMtl);
  const std::string obj = d.write("scene.obj", obj_with(std::string("f 1 4\0 3 2\n", 11)));
  expect_input_error([&] { load_obj(obj); }, obj, 7, "NUL byte at column 6");
}

// Same root cause, without NUL bytes: an mtllib naming a folder (the CLI
// said "penumbra: basic_filebuf::underflow error reading the file: Is a
// directory", naming no file).
TEST(FuzzRegression, MtllibNamingAFolder) {
  TempDir d;
  std::filesystem::create_directories(d.path() / "lib.mtl");
  const std::string obj = d.write("scene.obj", "mtllib lib.mtl\n" + std::string(kVerts) + "f 1 4 3 2\n");
  expect_input_error([&] { load_obj(obj); }, obj, 1, "material library 'lib.mtl' cannot be read");
  expect_input_error([&] { load_obj(obj); }, obj, 1, "is a folder, not a file");
}

TEST(FuzzRegression, ObjThatIsAFolder) {
  TempDir d;
  const std::string obj = d.file("scene.obj");
  std::filesystem::create_directories(obj);
  expect_input_error([&] { load_obj(obj); }, obj, 0, "cannot read OBJ file: is a folder, not a file");
}

// The fix also hands tinyobjloader the MTL texts the pre-scan read, so it
// opens no file itself. tinyobjloader splits mtllib on spaces and keeps a
// trailing empty name, which it asks for when the names before it are loaded
// already (it used to open the OBJ's folder for it and read nothing): that
// name must read as no library, and a library must not be read twice.
TEST(FuzzRegression, RepeatedMtllibWithTrailingSpaceLoads) {
  TempDir d;
  d.write("scene.mtl", kMtl);
  const std::string obj = d.write("scene.obj", "mtllib scene.mtl\nmtllib scene.mtl \n" + std::string(kVerts) +
                                                   "usemtl white\nf 1 4 3 2\n");
  const Scene s = load_obj(obj);
  ASSERT_EQ(s.polygons.size(), 1u);
  EXPECT_EQ(s.materials.size(), 2u);  // not read twice
}

// Found by inspection of tinyobjloader's number parser: it reads a malformed
// coordinate as 0 (or as its prefix) without a word, and hex as 0, so the
// vertex silently moved.
TEST(FuzzRegression, MalformedCoordinates) {
  TempDir d;
  d.write("scene.mtl", kMtl);
  for (const char* bad : {"1,5", "0x10", "abc", "1e", "-", ".", "1.5.2", "1e+"}) {
    const std::string obj =
        d.write("scene.obj", "mtllib scene.mtl\nv 0 0 0\nv 1 " + std::string(bad) + " 0\nv 1 0 1\nf 1 2 3\n");
    expect_input_error([&] { load_obj(obj); }, obj, 3, "the y coordinate '" + std::string(bad) + "' is not a number");
  }
}

TEST(FuzzRegression, VertexWithTwoCoordinates) {
  TempDir d;
  const std::string obj = d.write("scene.obj", "v 0 0 0\nv 1 0\nv 1 0 1\nf 1 2 3\n");
  expect_input_error([&] { load_obj(obj); }, obj, 2, "vertex 2 has 2 coordinates; a vertex needs x y z");
}

// Found by inspection: "0e500" is 0 to strtod but 0 * 5^500 = NaN to
// tinyobjloader. For vertices the stored values were checked already (this
// pins it); for Kd and Ke they were not (ReflectanceThatTinyobjReadsAsNan).
TEST(FuzzRegression, ZeroWithHugeExponentIsNotANumberToTinyobj) {
  TempDir d;
  const std::string obj = d.write("scene.obj", "v 0 0 0\nv 1 0e500 0\nv 1 0 1\nf 1 2 3\n");
  expect_input_error([&] { load_obj(obj); }, obj, 2, "vertex 2 has a non-finite y coordinate");
}

// Found by inspection, confirmed with fuzz_obj against the old loader
// ("normal not a unit vector"): at 1e153 the face's Newell normal squared
// overflows, so the polygon loaded with area Inf and a zero normal; near 1e308
// the scene's size was Inf and the message nonsense ("only 1 distinct
// vertices"). Coordinates are now limited to 1e12, below which Embree's
// single-precision products cannot overflow either.
TEST(FuzzRegression, CoordinatesBeyondSinglePrecisionRayTracing) {
  TempDir d;
  const std::string obj = d.write("scene.obj", "v 0 0 0\nv 1e308 0 0\nv 0 -1e308 1\nf 1 2 3\n");
  expect_input_error([&] { load_obj(obj); }, obj, 2, "vertex 2 has a x coordinate of 1e+308, beyond the 1e+12");
  const std::string ok = d.write("ok.obj", "v 0 0 0\nv 1e12 0 0\nv 0 -1e12 1\nf 1 2 3\n");
  const Scene s = load_obj(ok);
  ASSERT_EQ(s.polygons.size(), 1u);
  EXPECT_TRUE(std::isfinite(s.size()));
  EXPECT_TRUE(std::isfinite(s.polygons[0].area));
}

// Found by fuzz_obj (UBSan): tinyobjloader's number parser checks its
// exponent against INT_MAX / 10 before multiplying by 10, then adds the next
// digit: "1e-2147483649" overflows a signed int (tiny_obj_loader.h:980). The
// same parser reads every number of OBJ and MTL, so any field of either with
// an exponent of 10 digits or more is refused before tinyobjloader sees it.
TEST(FuzzRegression, ExponentThatOverflowsTinyobjsInt) {
  TempDir d;
  d.write("scene.mtl", kMtl);
  const std::string obj = d.write("scene.obj", "mtllib scene.mtl\nv 0 0 0\nv 1 0 0\nv 0 0 1e-21474836491\nf 1 2 3\n");
  expect_input_error([&] { load_obj(obj); }, obj, 4,
                     "number '1e-21474836491' has an exponent of 11 digits; at most 9 can be read");
  const std::string normal = d.write("n.obj", "vn 0 1 -.5E+2147483648\n" + obj_with("f 1 4 3 2\n"));
  expect_input_error([&] { load_obj(normal); }, normal, 1, "number '-.5E+2147483648' has an exponent of 10 digits");
  const std::string mtl = d.write("scene.mtl", "newmtl white\nKd 0.5 0.5 0.5\nNs 1e2147483649\n");
  const std::string uses = d.write("u.obj", obj_with("f 1 4 3 2\n"));
  expect_input_error([&] { load_obj(uses); }, mtl, 3, "number '1e2147483649' has an exponent of 10 digits");
  const std::string ok = d.write("ok.obj", "v 0 0 0\nv 1 0 0\nv 0 0 1e-999999999\nv 0 1 1.5e000000001\nf 1 2 4\n");
  EXPECT_EQ(load_obj(ok).polygons.size(), 1u);
}

// Found by fuzz_obj (UBSan): tinyobjloader's `vw` (skin weight) extension
// converts each joint index, a double, to int: 21474836480 is beyond int
// (undefined behaviour, tiny_obj_loader.h:2669). Penumbra has no use for skin
// weights, nor for `t` (tags), whose lines tinyobjloader allocates 3 x 8192
// values for and copies into every shape: 3000 of them (57 KB) took over
// 4 GB. Neither reaches tinyobjloader now.
TEST(FuzzRegression, SkinWeightAndTagExtensionsAreIgnored) {
  TempDir d;
  d.write("scene.mtl", kMtl);
  // The fuzzer's input, as it was: no faces, so a clean "no faces" now.
  const std::string crash =
      d.write("crash.obj", "mt\xef.mtl\nv\xa0" "0vt \nvw 0 21474836480\n]vw\x1dtgv\nvw 0 0\nvw 0\xdc.2");
  expect_input_error([&] { load_obj(crash); }, crash, 0, "OBJ has no faces");
  std::string text = obj_with("f 1 4 3 2\nvw 0 21474836480 0.5 nan 1\n");
  for (int k = 0; k < 3000; ++k) text += "t crease 8192/8192/8192\n";
  const std::string obj = d.write("scene.obj", text + "o second\nusemtl light\nf 1 2 3 4\n");
  const Scene s = load_obj(obj);
  ASSERT_EQ(s.polygons.size(), 2u);
  EXPECT_EQ(s.polygons[1].line, 3011);
}

// Found by inspection: tinyobjloader reads indices with atoi, whose overflow
// glibc truncates ("4294967298" is 2, "99999999999" is -1: the last vertex),
// and takes "2abc" as 2; the face silently used other vertices.
TEST(FuzzRegression, MalformedOrOverflowingFaceIndices) {
  TempDir d;
  d.write("scene.mtl", kMtl);
  for (const char* bad : {"4294967298", "99999999999", "2abc", "1/2/3/4", "/1", "1//", "+"}) {
    const std::string obj = d.write("scene.obj", obj_with("f 1 " + std::string(bad) + " 3\n"));
    expect_input_error([&] { load_obj(obj); }, obj, 7, "face vertex 2 is '" + std::string(bad) + "', not an index");
  }
  const std::string ok = d.write("ok.obj", obj_with("f 1/1 -2//1 3/1/1 +2\n"));
  EXPECT_EQ(load_obj(ok).polygons.size(), 1u);
}

// Found by inspection: tinyobjloader keeps a face's vertex count in an
// unsigned char, so a 259-gon loaded as a triangle and every later face
// started inside the wrong index list (silently: no check could see it).
// Faces are now limited to 255 vertices.
TEST(FuzzRegression, FaceWithMoreThan255Vertices) {
  TempDir d;
  std::string text = "v 0 0 0\nv 1 0 0\nv 1 1 0\nf";
  for (int k = 0; k < 257; ++k) {
    text += ' ';
    text += std::to_string(1 + k % 3);
  }
  const std::string obj = d.write("scene.obj", text + "\n");
  expect_input_error([&] { load_obj(obj); }, obj, 4, "face has 257 vertices; at most 255 are supported");
}

// ---- MTL --------------------------------------------------------------------------

// Found by fuzz_mtl (on a seed of the corpus): "Ke 1e39" is finite in double
// but the material keeps Ke in float, so the light's emission became Inf.
TEST(FuzzRegression, EmissionBeyondFloat) {
  TempDir d;
  const std::string mtl = d.write("scene.mtl", "newmtl white\nKd 0.5 0.5 0.5\nnewmtl light\nKd 0.5\nKe 1e39 1 1\n");
  const std::string obj = d.write("scene.obj", obj_with("usemtl light\nf 1 4 3 2\n"));
  expect_input_error([&] { load_obj(obj); }, mtl, 5,
                     "Ke of material 'light' is 1e+39 in the red channel: emitted radiance must be at most 3.40282e+38");
}

// The same disagreement as for vertices: tinyobjloader stores "0e500" as NaN.
TEST(FuzzRegression, ReflectanceThatTinyobjReadsAsNan) {
  TempDir d;
  const std::string mtl = d.write("scene.mtl", "newmtl white\nKd 0.5 0e500 0.5\n");
  const std::string obj = d.write("scene.obj", obj_with("f 1 4 3 2\n"));
  expect_input_error([&] { load_obj(obj); }, mtl, 2, "Kd of material 'white' is nan in the green channel");
}

// Found by inspection: a vertical tab is no separator to tinyobjloader, so
// "newmtl\vx" is no material to it; the pre-scan, which split on every space,
// saw one, checked line 2 as white's Kd while tinyobjloader stored line 4's,
// and Kd 7 loaded silently (clamped to 0.99999994).
TEST(FuzzRegression, VerticalTabIsNoSeparator) {
  TempDir d;
  const std::string mtl = d.write("scene.mtl", "newmtl white\nKd 0.5 0.5 0.5\nnewmtl\vx\nKd 0.5 7 0.5\n");
  const std::string obj = d.write("scene.obj", obj_with("f 1 4 3 2\n"));
  // To both readers line 4 belongs to 'white', whose Kd it replaces.
  expect_input_error([&] { load_obj(obj); }, mtl, 4, "Kd of material 'white' is 7 in the green channel");
}

// ---- camera -----------------------------------------------------------------------

// Found by fuzz_camera (on a seed of the corpus): look_at - eye overflowed
// to Inf, and every ray's direction was NaN. Since coordinates are capped at
// 1e12 (as OBJ vertices are) the camera is refused before the difference.
TEST(FuzzRegression, CameraWhoseViewDirectionOverflows) {
  expect_input_error(
      [] {
        parse_camera(R"({"eye":[1e308,0,0],
                         "look_at":[-1e308,0,0],"up":[0,1,0],"fov_y_deg":1e-300,"width":16384,"height":1})",
                     "cam.json");
      },
      "cam.json", 1, "\"eye\" has a coordinate of 1e+308, beyond the 1e+12");
}

// The same overflow one step later: a finite look_at - eye of 2e200 had a
// length squared of Inf, and the camera was refused for a wrong reason ("up"
// parallel to the view direction); an up of 1e-300 as "the zero vector".
// Directions are now computed on rescaled vectors (exactly, by powers of two);
// the eye is now at the 1e12 cap, the up still tiny.
TEST(FuzzRegression, CameraWithHugeOrTinyVectorsGivesUnitRays) {
  const CameraSpec c = parse_camera(
      R"({"eye":[1e12,0,0],"look_at":[-1e12,0,0],"up":[0,1e-300,1e-310],"fov_y_deg":40,"width":8,"height":8})",
      "cam.json");
  const PinholeCamera cam(c, c.width, c.height);
  for (double x : {0.0, 4.0, 8.0})
    for (double y : {0.0, 4.0, 8.0}) {
      const Ray r = cam.ray(x, y);
      EXPECT_TRUE(is_finite(r.direction)) << x << " " << y;
      EXPECT_NEAR(length(r.direction), 1, 1e-12);
    }
  EXPECT_NEAR(cam.ray(4, 4).direction.x, -1, 1e-12);
  EXPECT_GT(cam.ray(4, 0).direction.y, 0);  // the top row looks up
}

// Same root cause as MtllibWithNulBytesNamingTheFolder: load_camera on a
// folder threw std::ios_base::failure from std::ifstream's buffer, and the
// CLI's message named no file.
TEST(FuzzRegression, CameraFileThatIsAFolder) {
  TempDir d;
  const std::string cam = d.file("scene.camera.json");
  std::filesystem::create_directories(cam);
  expect_input_error([&] { load_camera(cam); }, cam, 0, "cannot read camera file: is a folder, not a file");
}

}  // namespace
}  // namespace penumbra
