// The lit mesh as glTF 2.0: what a viewer reads from the file (decoded here
// by a reader of the test's own, not by read_gltf), the round trip through
// read_gltf, and the commands that choose the format by the extension. The
// Khronos validator and a real browser check the same files in
// tests/viewer/walkthrough_test.sh.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>

#include "io/gltf.h"
#include "io/image.h"
#include "support/run.h"
#include "util/error.h"

namespace penumbra {
namespace {

using nlohmann::json;
using test::TempDir;
constexpr double kPi = 3.14159265358979323846;

/// Two squares side by side on polygons 0 and 1, with the shared edge's
/// vertices duplicated (as on a D0 edge) and carrying different values.
Mesh two_squares(const Vec3& offset = {}) {
  Mesh m;
  const double xs[] = {0, 1, 1, 2};
  for (int side = 0; side < 2; ++side)
    for (double z : {0.0, 1.0})
      for (int k = 0; k < 2; ++k) {
        m.positions.push_back(offset + Vec3{xs[2 * side + k], 0.3 * z, z});  // x = 1 twice: a D0 edge
        m.vertex_polygon.push_back(side);
        const float b = float(1 + 3 * side + k + z);
        m.radiosity.push_back(Rgb(b, 0.5f * b, 0.25f * b));
      }
  for (int side = 0; side < 2; ++side) {
    const int o = 4 * side;  // vertices o..o+3: (x0,z0) (x1,z0) (x0,z1) (x1,z1); CCW seen from +Y
    m.triangles.push_back({o, o + 2, o + 1});
    m.triangles.push_back({o + 1, o + 2, o + 3});
    m.triangle_polygon.insert(m.triangle_polygon.end(), {side, side});
  }
  return m;
}

/// A glTF file decoded by hand: the document and its binary buffer.
struct Decoded {
  json doc;
  std::string bin;

  std::vector<float> floats(int accessor) const {
    const json& a = doc["accessors"][std::size_t(accessor)];
    EXPECT_EQ(a["componentType"], 5126);
    const json& v = doc["bufferViews"][a["bufferView"].get<std::size_t>()];
    std::vector<float> out(v["byteLength"].get<std::size_t>() / 4);
    std::memcpy(out.data(), bin.data() + v["byteOffset"].get<std::size_t>(), out.size() * 4);
    return out;
  }
  std::vector<float> attribute(const char* name) const {
    return floats(doc["meshes"][0]["primitives"][0]["attributes"][name]);
  }
};

Decoded decode_glb(const std::string& bytes) {
  auto u32 = [&](std::size_t at) {
    std::uint32_t v = 0;
    std::memcpy(&v, bytes.data() + at, 4);
    return v;
  };
  EXPECT_EQ(bytes.substr(0, 4), "glTF");
  EXPECT_EQ(u32(4), 2u);
  EXPECT_EQ(u32(8), bytes.size());
  const std::size_t json_size = u32(12);
  EXPECT_EQ(json_size % 4, 0u);
  Decoded d{json::parse(bytes.substr(20, json_size)), bytes.substr(28 + json_size, u32(20 + json_size))};
  EXPECT_EQ(d.bin.size(), d.doc["buffers"][0]["byteLength"].get<std::size_t>());
  return d;
}

Vec3 rotate(const std::array<double, 4>& q, const Vec3& v) {  // q = (x, y, z, w)
  const Vec3 u{q[0], q[1], q[2]};
  return u * (2 * dot(u, v)) + v * (q[3] * q[3] - dot(u, u)) + cross(u, v) * (2 * q[3]);
}

TEST(Gltf, RoundTripKeepsEveryVertexAndValue) {
  TempDir dir;
  const Mesh m = two_squares();
  const std::vector<int> obj_face = {7, 9};
  for (const char* name : {"lit.glb", "lit.gltf"}) {
    write_gltf(dir.file(name), m, obj_face, {});
    const Mesh r = read_gltf(dir.file(name));
    ASSERT_EQ(r.vertex_count(), m.vertex_count()) << name << ": the D0 copies must stay apart";
    ASSERT_EQ(r.triangles, m.triangles) << name;
    for (std::size_t v = 0; v < m.vertex_count(); ++v) {
      EXPECT_LT(length(r.positions[v] - m.positions[v]), 1e-6) << name;
      for (int c = 0; c < 3; ++c) EXPECT_EQ(r.radiosity[v][c], m.radiosity[v][c]) << name;
      EXPECT_EQ(r.vertex_polygon[v], obj_face[std::size_t(m.vertex_polygon[v])]) << name;
    }
  }
}

TEST(Gltf, MetresYUpAndOneRecordedExposure) {
  TempDir dir;
  const Mesh m = two_squares();
  GltfWriteOptions o;
  o.metres_per_unit = 0.001;
  o.unit = "mm";
  o.z_up = true;
  o.exposure = 0.8;
  o.version = "9.9.9";
  write_gltf(dir.file("lit.glb"), m, {}, o);
  const Decoded d = decode_glb(test::slurp(dir.file("lit.glb")));
  const json& extras = d.doc["asset"]["extras"];
  EXPECT_EQ(extras["exposure"], 0.8);
  EXPECT_EQ(extras["unit"], "mm");
  EXPECT_EQ(extras["penumbra_version"], "9.9.9");
  EXPECT_EQ(d.doc["extensionsUsed"][0], "KHR_materials_unlit");
  ASSERT_TRUE(d.doc["materials"][0]["extensions"].contains("KHR_materials_unlit"));
  const auto t = d.doc["nodes"][0]["translation"].get<std::array<double, 3>>();
  const std::vector<float> p = d.attribute("POSITION"), colour = d.attribute("COLOR_0");
  for (std::size_t v = 0; v < m.vertex_count(); ++v) {
    const Vec3& s = m.positions[v];  // +Z up turned to +Y up: (x, y, z) -> (x, z, -y), then metres
    const Vec3 want{0.001 * s.x, 0.001 * s.z, -0.001 * s.y};
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(double(p[3 * v + std::size_t(a)]) + t[std::size_t(a)], want[a], 1e-9);
    for (int c = 0; c < 3; ++c)
      EXPECT_NEAR(colour[3 * v + std::size_t(c)], std::min(1.0, 0.8 * double(m.radiosity[v][c]) / kPi), 1e-7);
  }
}

TEST(Gltf, CameraLooksWhereTheSceneCameraLooks) {
  TempDir dir;
  GltfWriteOptions o;
  o.z_up = true;
  o.camera = GltfView{{3, -4, 2}, {0.5, 0.5, 0.2}, {0, 0, 1}, 50, 1.5};
  write_gltf(dir.file("lit.glb"), two_squares(), {}, o);
  const Decoded d = decode_glb(test::slurp(dir.file("lit.glb")));
  ASSERT_EQ(d.doc["scenes"][0]["nodes"].size(), 2u);
  const json& node = d.doc["nodes"][1];
  const json& cam = d.doc["cameras"][node["camera"].get<std::size_t>()]["perspective"];
  EXPECT_NEAR(cam["yfov"].get<double>(), 50 * kPi / 180, 1e-12);
  EXPECT_EQ(cam["aspectRatio"], 1.5);
  const auto q = node["rotation"].get<std::array<double, 4>>();
  const auto eye = node["translation"].get<std::array<double, 3>>();
  EXPECT_NEAR(eye[0], 3, 1e-12);
  EXPECT_NEAR(eye[1], 2, 1e-12);  // scene z
  EXPECT_NEAR(eye[2], 4, 1e-12);  // - scene y
  const Vec3 look = normalize(Vec3{0.5 - 3, 0.2 - 2, -0.5 - 4});  // look_at - eye in glTF axes
  EXPECT_LT(length(rotate(q, {0, 0, -1}) - look), 1e-12) << "glTF cameras look down their -Z";
  const Vec3 up = rotate(q, {0, 1, 0});
  EXPECT_NEAR(dot(up, look), 0, 1e-12);
  EXPECT_GT(up.y, 0.5) << "the scene's +Z up is glTF's +Y";
}

TEST(Gltf, ShadowBoundariesAreLinesOfASecondScene) {
  TempDir dir;
  GltfWriteOptions o;
  o.edges = {{Vec3{0, 0, 0}, Vec3{1, 0, 0}}, {Vec3{1, 0, 0}, Vec3{1, 0.3, 1}}};
  o.edge_kinds = {0, 2};
  write_gltf(dir.file("lit.glb"), two_squares(), {}, o);
  const Decoded d = decode_glb(test::slurp(dir.file("lit.glb")));
  EXPECT_EQ(d.doc["scene"], 0) << "viewers show the lit mesh";
  ASSERT_EQ(d.doc["scenes"].size(), 2u);
  const json& node = d.doc["nodes"][d.doc["scenes"][1]["nodes"][0].get<std::size_t>()];
  const json& prim = d.doc["meshes"][node["mesh"].get<std::size_t>()]["primitives"][0];
  EXPECT_EQ(prim["mode"], 1) << "lines";
  const std::vector<float> p = d.floats(prim["attributes"]["POSITION"]), kind = d.floats(prim["attributes"]["_KIND"]);
  const auto t = node["translation"].get<std::array<double, 3>>();
  ASSERT_EQ(kind, (std::vector<float>{0, 0, 2, 2}));
  for (std::size_t e = 0; e < 2; ++e)
    for (std::size_t end = 0; end < 2; ++end)
      for (int a = 0; a < 3; ++a)
        EXPECT_NEAR(double(p[6 * e + 3 * end + std::size_t(a)]) + t[std::size_t(a)], o.edges[e][end][a], 1e-6);
  EXPECT_EQ(read_gltf(dir.file("lit.glb")).triangle_count(), two_squares().triangle_count())
      << "reading takes the default scene only";
}

TEST(Gltf, FarFromTheOriginKeepsPrecision) {
  TempDir dir;
  const Mesh m = two_squares({1e7, -3e7, 2e7});
  write_gltf(dir.file("far.glb"), m, {}, {});
  const Mesh r = read_gltf(dir.file("far.glb"));
  for (std::size_t v = 0; v < m.vertex_count(); ++v)
    EXPECT_LT(length(r.positions[v] - m.positions[v]), 1e-6) << "float keeps 2^-24 of the mesh's own size";
}

TEST(Gltf, RefusesWhatAViewerCouldNotShow) {
  TempDir dir;
  Mesh m = two_squares();
  m.radiosity[3].g = std::nanf("");
  EXPECT_THROW(write_gltf(dir.file("nan.glb"), m, {}, {}), RunError);
  EXPECT_THROW(write_gltf(dir.file("empty.glb"), Mesh{}, {}, {}), RunError);
  EXPECT_FALSE(std::filesystem::exists(dir.file("nan.glb")));
  dir.write("bad.gltf", R"({"asset":{"version":"1.0"}})");
  EXPECT_THROW(read_gltf(dir.file("bad.gltf")), InputError);
  dir.write("nolight.gltf", R"({"asset":{"version":"2.0"},"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],)"
                            R"("meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}]})");
  try {
    read_gltf(dir.file("nolight.gltf"));
    FAIL() << "a mesh with no light was read";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("neither _RADIOSITY nor COLOR_0"), std::string::npos) << e.what();
  }
}

// Hostile structure in an otherwise valid file: a node graph that repeats
// (which a recursive reader would walk exponentially often), an accessor whose
// count overflows its buffer's bounds, float indices.
TEST(Gltf, HostileStructureIsRefusedNotWalked) {
  TempDir dir;
  write_gltf(dir.file("ok.gltf"), two_squares(), {}, {});
  const json good = json::parse(test::slurp(dir.file("ok.gltf")));
  const auto refused = [&](json doc, const std::string& fragment) {
    dir.write("bad.gltf", doc.dump());
    try {
      read_gltf(dir.file("bad.gltf"));
      ADD_FAILURE() << "accepted: " << fragment;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
      EXPECT_EQ(e.file(), dir.file("bad.gltf"));
    }
  };
  json cycle = good;
  cycle["nodes"][0]["children"] = {0};
  refused(cycle, "reached twice");
  json diamond = good;  // 40 levels of nodes each naming the next twice: 2^40 walks
  diamond["nodes"] = json::array();
  for (int k = 0; k < 40; ++k) diamond["nodes"].push_back({{"children", {k + 1, k + 1}}});
  diamond["nodes"].push_back({{"mesh", 0}});
  diamond["scenes"][0]["nodes"] = {0};
  refused(diamond, "reached twice");
  json huge = good;
  huge["accessors"][0]["count"] = std::size_t(1) << 62;
  refused(huge, "reaches past its buffer");
  json float_indices = good;
  const std::size_t ia = good["meshes"][0]["primitives"][0]["indices"];
  float_indices["accessors"][ia]["componentType"] = 5126;
  refused(float_indices, "indices stored as floats");
  json bad_type = good;
  bad_type["asset"]["extras"] = 5;
  refused(bad_type, "wrong type");
  // Found by fuzz_gltf: a URI that is no data URI is a file beside the glTF;
  // when it is missing the error names the glTF (and the buffer's file).
  json external = good;
  external["buffers"][0]["uri"] = "dat!:application/octet-stream;base64,AAAA";
  refused(external, "buffer 0 (");
  // Found by fuzz_gltf: a float where an integer belongs (nlohmann casts it,
  // undefined behaviour beyond int).
  json fractional = good;
  fractional["accessors"][0]["componentType"] = 512688877776.88;
  refused(fractional, "componentType is 512688877776.88, not a non-negative integer");
  json negative = good;
  negative["accessors"][0]["count"] = -3;
  refused(negative, "count is -3");
}

const char* kScene =
    "mtllib s.mtl\nv 0 0 0\nv 1 0 0\nv 1 0 1\nv 0 0 1\nv 0.3 1 0.3\nv 0.7 1 0.3\nv 0.7 1 0.7\nv 0.3 1 0.7\n"
    "usemtl white\nf 1 4 3 2\nusemtl light\nf 5 6 7 8\n";
const char* kMtl = "newmtl white\nKd 0.5 0.5 0.5\nnewmtl light\nKd 0 0 0\nKe 5 5 5\n";

TEST(Gltf, TheCommandsChooseTheFormatByTheExtension) {
  TempDir dir;
  dir.write("s.mtl", kMtl);
  const std::string scene = dir.write("s.obj", kScene);
  const auto run = [&](const std::string& args) { return test::run_penumbra(args, dir); };
  const auto bad = run("mesh '" + scene + "' -o '" + dir.file("lit.obj") + "' --quiet");
  EXPECT_EQ(bad.exit_code, 2) << bad.err;
  EXPECT_NE(bad.err.find(".ply, .glb, .gltf"), std::string::npos) << bad.err;
  EXPECT_FALSE(std::filesystem::exists(dir.file("lit.obj")));
  ASSERT_EQ(run("mesh '" + scene + "' -o '" + dir.file("lit.glb") + "' --unit m --quiet").exit_code, 0);
  EXPECT_EQ(test::slurp(dir.file("lit.glb")).substr(0, 4), "glTF");
  const std::string cam = dir.write("c.json", R"({"eye":[0.5,0.5,-2],"look_at":[0.5,0.3,0.5],"up":[0,1,0],)"
                                               R"("fov_y_deg":40,"width":24,"height":16})");
  const auto r = run("render '" + dir.file("lit.glb") + "' -o '" + dir.file("img.png") + "' --camera '" + cam +
                     "' --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(test::slurp(dir.file("img.png")).substr(1, 3), "PNG") << "-o IMAGE.png writes a PNG";
  EXPECT_EQ(read_png(dir.file("img.png")).width, 24);
  const auto guessed = run("mesh '" + scene + "' -o '" + dir.file("g.gltf") + "'");
  EXPECT_NE(guessed.err.find("give --unit"), std::string::npos) << "a guessed unit is said: " << guessed.err;
}

}  // namespace
}  // namespace penumbra
