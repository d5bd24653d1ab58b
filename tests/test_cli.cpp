// The command line as a user meets it: exit codes, the one-line error
// format "penumbra: FILE:LINE: what is wrong", and no output left behind.
#include <gtest/gtest.h>

#include <filesystem>
#include <regex>

#include "io/image.h"
#include "io/ply.h"
#include "support/run.h"

namespace penumbra {
namespace {

using test::RunResult;
using test::TempDir;

const char* kMtl =
    "newmtl white\nKd 0.5 0.5 0.5\n"
    "newmtl light\nKd 0 0 0\nKe 5 5 5\n";

// A light square above a floor square, facing each other.
std::string small_obj(const std::string& mtllib = "scene.mtl") {
  return "mtllib " + mtllib +
         "\n"
         "v 0 0 0\nv 1 0 0\nv 1 0 1\nv 0 0 1\n"
         "v 0.3 1 0.3\nv 0.7 1 0.3\nv 0.7 1 0.7\nv 0.3 1 0.7\n"
         "usemtl white\nf 1 4 3 2\n"
         "usemtl light\nf 5 6 7 8\n";
}

const char* kCamera = R"({"eye":[0.5,0.5,-2],"look_at":[0.5,0.5,0.5],"up":[0,1,0],"fov_y_deg":40,"width":32,"height":24})";

struct BadInput {
  const char* name;
  std::string obj, mtl, camera;
  std::string file;  // which file the message must name
  int line;          // and which line (0: no line)
  const char* fragment;
};

/// How gtest prints a case in the test list and in failures.
void PrintTo(const BadInput& b, std::ostream* os) {
  *os << b.name << " (" << b.file << (b.line > 0 ? ":" + std::to_string(b.line) : std::string()) << ": \""
      << b.fragment << "\")";
}

std::vector<BadInput> bad_inputs() {
  const std::string obj = small_obj();
  auto replace = [](std::string s, const std::string& a, const std::string& b) {
    s.replace(s.find(a), a.size(), b);
    return s;
  };
  return {
      {"missing_mtl", small_obj("nowhere.mtl"), kMtl, kCamera, "scene.obj", 1, "nowhere.mtl"},
      {"unknown_material", replace(obj, "usemtl light", "usemtl nosuch"), kMtl, kCamera, "scene.obj", 12, "nosuch"},
      {"nan_coordinate", replace(obj, "v 1 0 0\n", "v 1 nan 0\n"), kMtl, kCamera, "scene.obj", 3, ""},
      {"inf_coordinate", replace(obj, "v 1 0 0\n", "v 1 inf 0\n"), kMtl, kCamera, "scene.obj", 3, ""},
      {"two_vertex_face", replace(obj, "f 1 4 3 2", "f 1 2 1"), kMtl, kCamera, "scene.obj", 11, "3"},
      {"non_planar", replace(obj, "v 1 0 1\n", "v 1 0.5 1\n"), kMtl, kCamera, "scene.obj", 11, "planar"},
      {"kd_out_of_range", obj, replace(kMtl, "Kd 0.5 0.5 0.5", "Kd 0.5 1.5 0.5"), kCamera, "scene.mtl", 2, "Kd"},
      {"kd_one", obj, replace(kMtl, "Kd 0.5 0.5 0.5", "Kd 1 1 1"), kCamera, "scene.mtl", 2, "Kd"},
      {"negative_ke", obj, replace(kMtl, "Ke 5 5 5", "Ke 5 -1 5"), kCamera, "scene.mtl", 5, "Ke"},
      {"malformed_camera", obj, kMtl, "{\"eye\": [0, 0,\n  oops ]}", "scene.camera.json", 2, ""},
      {"camera_missing_key", obj, kMtl, R"({"eye":[0,0,1],"look_at":[0,0,0]})", "scene.camera.json", 0, "missing key"},
  };
}

/// small_obj with a floating square occluder between the floor and the light.
std::string small_obj_with_occluder() {
  return small_obj() +
         "v 0.4 0.5 0.4\nv 0.6 0.5 0.4\nv 0.6 0.5 0.6\nv 0.4 0.5 0.6\n"
         "usemtl white\nf 9 12 11 10\n";
}

class CliBadInput : public ::testing::TestWithParam<BadInput> {};

TEST_P(CliBadInput, RefusedWithFileLineAndNoOutput) {
  const BadInput& b = GetParam();
  TempDir dir;
  const std::string obj = dir.write("scene.obj", b.obj);
  dir.write("scene.mtl", b.mtl);
  dir.write("scene.camera.json", b.camera);
  const std::string exr = dir.file("out.exr"), ply = dir.file("out.ply");
  const RunResult r = test::run_penumbra("render '" + obj + "' -o '" + exr + "' --png '" + dir.file("o.png") +
                                             "' --lit-mesh '" + ply + "' --quiet",
                                         dir);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  std::string where = dir.file(b.file) + ':';
  if (b.line > 0) where += std::to_string(b.line) + ':';
  EXPECT_NE(r.err.find("penumbra: " + where), std::string::npos) << "stderr: " << r.err << "\nwanted " << where;
  EXPECT_NE(r.err.find(b.fragment), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(exr));
  EXPECT_FALSE(std::filesystem::exists(ply));
  EXPECT_FALSE(std::filesystem::exists(dir.file("o.png")));
  // Nothing else was left in the folder (no temporary files).
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.path())) files += e.is_regular_file();
  EXPECT_EQ(files, 5);  // obj, mtl, camera, stdout, stderr
}

INSTANTIATE_TEST_SUITE_P(All, CliBadInput, ::testing::ValuesIn(bad_inputs()),
                         [](const auto& info) { return std::string(info.param.name); });

TEST(Cli, MissingSceneNamesTheFile) {
  TempDir dir;
  const RunResult r = test::run_penumbra("mesh '" + dir.file("absent.obj") + "' -o '" + dir.file("x.ply") + "'", dir);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("penumbra: " + dir.file("absent.obj") + ":"), std::string::npos) << r.err;
}

TEST(Cli, UsageErrorsExitTwo) {
  TempDir dir;
  EXPECT_EQ(test::run_penumbra("", dir).exit_code, 2);
  EXPECT_EQ(test::run_penumbra("mesh", dir).exit_code, 2);
  EXPECT_EQ(test::run_penumbra("mesh a.obj -o b.ply --bounces -3", dir).exit_code, 2);
  EXPECT_EQ(test::run_penumbra("mesh a.obj -o b.ply --mesh wavelets", dir).exit_code, 2);
  EXPECT_EQ(test::run_penumbra("frobnicate", dir).exit_code, 2);
}

TEST(Cli, HelpAndVersion) {
  TempDir dir;
  for (const char* cmd : {"--help", "mesh --help", "render --help", "reference --help"}) {
    const RunResult r = test::run_penumbra(cmd, dir);
    EXPECT_EQ(r.exit_code, 0) << cmd;
    EXPECT_NE(r.out.find("Usage"), std::string::npos) << cmd;
  }
  const RunResult v = test::run_penumbra("--version", dir);
  EXPECT_EQ(v.exit_code, 0);
  EXPECT_NE(v.out.find("penumbra"), std::string::npos);
}

TEST(Cli, MeshThenReRenderThePly) {
  TempDir dir;
  const std::string obj = dir.write("scene.obj", small_obj());
  dir.write("scene.mtl", kMtl);
  dir.write("scene.camera.json", kCamera);
  const std::string ply = dir.file("lit.ply"), report = dir.file("r.json");
  RunResult r = test::run_penumbra("mesh '" + obj + "' -o '" + ply + "' --max-edge 0.2 --report '" + report + "'", dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Mesh lit = read_ply(ply);
  EXPECT_GT(lit.triangle_count(), 20u);
  // Re-render the lit mesh with the scene's camera (found beside the OBJ via --camera).
  const std::string exr = dir.file("view.exr");
  r = test::run_penumbra("render '" + ply + "' -o '" + exr + "' --camera '" + dir.file("scene.camera.json") +
                             "' --png '" + dir.file("view.png") + "' --quiet",
                         dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(r.err.empty()) << "--quiet printed: " << r.err;
  const Image img = read_exr(exr);
  EXPECT_EQ(img.width, 32);
  EXPECT_EQ(img.height, 24);
  EXPECT_TRUE(std::filesystem::exists(dir.file("view.png")));
  // The report has the fixed keys of DESIGN.md §6.
  std::ifstream in(report);
  std::stringstream ss;
  ss << in.rdbuf();
  for (const char* key : {"\"timings_s\"", "\"load\"", "\"mesh\"", "\"direct\"", "\"solve\"", "\"render\"",
                          "\"total\"", "\"counts\"", "\"polygons\"", "\"lights\"", "\"elements\"",
                          "\"vertices\"", "\"rays\"", "\"discontinuities\"", "\"d0\"", "\"d1\"", "\"d2\"",
                          "\"pairs\"", "\"culled\"", "\"unoccluded\"", "\"partial\"", "\"umbra\"",
                          "\"solver\"", "\"method\"", "\"iterations\"", "\"residual\"", "\"emitted\"",
                          "\"absorbed\""})
    EXPECT_NE(ss.str().find(key), std::string::npos) << key;
}

TEST(Cli, ThreadsGiveIdenticalBytes) {
  TempDir dir;
  // With an occluder, so shadow events, backprojection and adaptive
  // refinement all run in parallel.
  const std::string obj = dir.write("scene.obj", small_obj_with_occluder());
  dir.write("scene.mtl", kMtl);
  dir.write("scene.camera.json", kCamera);
  for (const std::string t : {"1", "2"}) {
    const RunResult r = test::run_penumbra("render '" + obj + "' -o '" + dir.file("t" + t + ".exr") +
                                               "' --lit-mesh '" + dir.file("t" + t + ".ply") +
                                               "' --adaptive 2 --threads " + t + " --quiet",
                                           dir);
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  auto bytes = [&](const std::string& n) { return test::slurp(dir.file(n)); };
  EXPECT_EQ(bytes("t1.ply"), bytes("t2.ply"));
  EXPECT_EQ(bytes("t1.exr"), bytes("t2.exr"));
}

}  // namespace
}  // namespace penumbra

namespace penumbra {
namespace {

TEST(Cli, SvgDrawsOneReceiver) {
  TempDir dir;
  // The floor of small_obj with a floating occluder between it and the light.
  const std::string obj = dir.write("scene.obj", small_obj_with_occluder());
  dir.write("scene.mtl", kMtl);
  const std::string svg = dir.file("floor.svg");
  RunResult r = test::run_penumbra("svg '" + obj + "' -o '" + svg + "' --polygon 0 --max-edge 0.2 --quiet", dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::ifstream in(svg);
  std::stringstream ss;
  ss << in.rdbuf();
  EXPECT_EQ(ss.str().rfind("<svg", 0), 0u);
  EXPECT_NE(ss.str().find("polygon 0"), std::string::npos);
  EXPECT_NE(ss.str().find("<line"), std::string::npos) << "no shadow boundary drawn";
  r = test::run_penumbra("svg '" + obj + "' -o '" + dir.file("x.svg") + "' --polygon 99 --quiet", dir);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("no polygon 99"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace penumbra
