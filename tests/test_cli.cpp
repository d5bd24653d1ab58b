// The command line as a user meets it: exit codes, the one-line error
// format "penumbra: FILE:LINE: what is wrong", and no output left behind.
#include <gtest/gtest.h>

#include <sys/stat.h>
#include <sys/wait.h>

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "io/image.h"
#include "io/ply.h"
#include "support/run.h"
#include "util/log.h"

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

/// Camera k of a small walkthrough around small_obj's scene.
std::string fmt_camera(int k) {
  return "{\"eye\":[" + std::to_string(0.2 * k) + ",0.5,-2],\"look_at\":[0.5,0.3,0.5],\"up\":[0,1,0],"
         "\"fov_y_deg\":40,\"width\":24,\"height\":16}";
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
    const std::size_t at = s.find(a);
    if (at == std::string::npos) throw std::logic_error("bad_inputs: no '" + a + "' to replace");
    s.replace(at, a.size(), b);
    return s;
  };
  std::string big_face = "f 1 2 3 4 5 6 7 8";  // 258 vertex references
  for (int i = 0; i < 250; ++i) big_face += " 1";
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
      {"ke_word", obj, replace(kMtl, "Ke 5 5 5", "Ke abc 1 1"), kCamera, "scene.mtl", 5, "'abc' is not a number"},
      {"ke_two_values", obj, replace(kMtl, "Ke 5 5 5", "Ke 5 5"), kCamera, "scene.mtl", 5, "has 2 values"},
      {"kd_word", obj, replace(kMtl, "Kd 0.5 0.5 0.5", "Kd 0.5 x 0.5"), kCamera, "scene.mtl", 2, "'x' is not a number"},
      {"bowtie_face", replace(obj, "f 1 4 3 2", "f 1 3 4 2"), kMtl, kCamera, "scene.obj", 11, "self-intersecting"},
      {"camera_eye_far", obj, kMtl, R"({"eye":[1e20,0.5,-2],"look_at":[0.5,0.5,0.5],"up":[0,1,0],"fov_y_deg":40})",
       "scene.camera.json", 1, "beyond the 1e+12"},
      // OBJ
      {"face_index_zero", replace(obj, "f 1 4 3 2", "f 0 4 3 2"), kMtl, kCamera, "scene.obj", 11, "zero value"},
      {"face_index_past_end", replace(obj, "f 1 4 3 2", "f 1 4 3 99"), kMtl, kCamera, "scene.obj", 11,
       "vertex 99, outside the 8 vertices"},
      {"face_negative_past_start", replace(obj, "f 1 4 3 2", "f -99 4 3 2"), kMtl, kCamera, "scene.obj", 11,
       "outside the 8 vertices"},
      {"face_word", replace(obj, "f 1 4 3 2", "f 1 a 3 2"), kMtl, kCamera, "scene.obj", 11, "'a', not an index"},
      {"face_index_overflow", replace(obj, "f 1 4 3 2", "f 1 4 3 99999999999999999999"), kMtl, kCamera,
       "scene.obj", 11, "not an index"},
      {"face_two_distinct", replace(obj, "f 1 4 3 2", "f 1 2 2"), kMtl, kCamera, "scene.obj", 11,
       "only 2 distinct vertices"},
      {"vertex_two_coordinates", replace(obj, "v 1 0 0\n", "v 1 0\n"), kMtl, kCamera, "scene.obj", 3,
       "has 2 coordinates"},
      {"vertex_word", replace(obj, "v 1 0 0\n", "v 1 zz 0\n"), kMtl, kCamera, "scene.obj", 3, "'zz' is not a number"},
      {"vertex_huge", replace(obj, "v 1 0 0\n", "v 1e300 0 0\n"), kMtl, kCamera, "scene.obj", 3, "beyond the 1e+12"},
      {"usemtl_no_name", replace(obj, "usemtl light", "usemtl"), kMtl, kCamera, "scene.obj", 12, "usemtl ''"},
      {"mtllib_no_name", replace(obj, "mtllib scene.mtl", "mtllib"), kMtl, kCamera, "scene.obj", 10,
       "defined: none"},
      {"exponent_ten_digits", replace(obj, "v 1 0 0\n", "v 1e0000000001 0 0\n"), kMtl, kCamera, "scene.obj", 3,
       "exponent of 10 digits"},
      {"hex_coordinate", replace(obj, "v 1 0 0\n", "v 0x10 0 0\n"), kMtl, kCamera, "scene.obj", 3,
       "'0x10' is not a number"},
      {"decimal_comma", replace(obj, "v 1 0 0\n", "v 1,5 0 0\n"), kMtl, kCamera, "scene.obj", 3,
       "'1,5' is not a number"},
      {"overflowing_coordinate", replace(obj, "v 1 0 0\n", "v 1e999 0 0\n"), kMtl, kCamera, "scene.obj", 3,
       "non-finite x coordinate"},
      {"vertex_no_coordinates", replace(obj, "v 1 0 0\n", "v\n"), kMtl, kCamera, "scene.obj", 3, "has 0 coordinates"},
      {"face_one_vertex", replace(obj, "f 1 4 3 2", "f 1"), kMtl, kCamera, "scene.obj", 11, "face has 1 vertices"},
      {"face_no_vertices", replace(obj, "f 1 4 3 2", "f"), kMtl, kCamera, "scene.obj", 11, "face has 0 vertices"},
      {"face_index_minus_zero", replace(obj, "f 1 4 3 2", "f 1 4 3 -0"), kMtl, kCamera, "scene.obj", 11,
       "zero value"},
      {"face_too_many_vertices", replace(obj, "f 1 4 3 2", big_face), kMtl, kCamera, "scene.obj", 11,
       "at most 255 are supported"},
      // MTL
      {"kd_nan", obj, replace(kMtl, "Kd 0.5 0.5 0.5", "Kd nan 0.5 0.5"), kCamera, "scene.mtl", 2, "not finite"},
      {"kd_inf", obj, replace(kMtl, "Kd 0.5 0.5 0.5", "Kd 0.5 inf 0.5"), kCamera, "scene.mtl", 2, "not finite"},
      {"kd_negative", obj, replace(kMtl, "Kd 0.5 0.5 0.5", "Kd -0.1 0.5 0.5"), kCamera, "scene.mtl", 2,
       "below the allowed [0, 1)"},
      {"kd_four_values", obj, replace(kMtl, "Kd 0.5 0.5 0.5", "Kd 0.5 0.5 0.5 0.5"), kCamera, "scene.mtl", 2,
       "has 4 values"},
      {"kd_no_values", obj, replace(kMtl, "Kd 0.5 0.5 0.5", "Kd"), kCamera, "scene.mtl", 2, "has 0 values"},
      {"ke_nan", obj, replace(kMtl, "Ke 5 5 5", "Ke nan 5 5"), kCamera, "scene.mtl", 5, "must be finite"},
      {"ke_inf", obj, replace(kMtl, "Ke 5 5 5", "Ke inf 5 5"), kCamera, "scene.mtl", 5, "must be finite"},
      {"ke_beyond_float", obj, replace(kMtl, "Ke 5 5 5", "Ke 1e300 5 5"), kCamera, "scene.mtl", 5,
       "single precision"},
      {"newmtl_no_name", obj, replace(kMtl, "newmtl light", "newmtl"), kCamera, "scene.obj", 12, "usemtl 'light'"},
      {"kd_one_grey_value_of_one", obj, replace(kMtl, "Kd 0.5 0.5 0.5", "Kd 1"), kCamera, "scene.mtl", 2,
       "a reflectance must be below 1"},
      {"ke_one_negative_value", obj, replace(kMtl, "Ke 5 5 5", "Ke -1"), kCamera, "scene.mtl", 5,
       "must not be negative"},
      {"kd_decimal_comma", obj, replace(kMtl, "Kd 0.5 0.5 0.5", "Kd 0,5 0.5 0.5"), kCamera, "scene.mtl", 2,
       "'0,5' is not a number"},
      // Camera
      {"fov_zero", obj, kMtl, R"({"eye":[0.5,0.5,-2],"look_at":[0.5,0.5,0.5],"up":[0,1,0],"fov_y_deg":0})",
       "scene.camera.json", 1, "must be in (0, 180) degrees"},
      {"fov_180", obj, kMtl, R"({"eye":[0.5,0.5,-2],"look_at":[0.5,0.5,0.5],"up":[0,1,0],"fov_y_deg":180})",
       "scene.camera.json", 1, "must be in (0, 180) degrees"},
      {"fov_word", obj, kMtl, R"({"eye":[0.5,0.5,-2],"look_at":[0.5,0.5,0.5],"up":[0,1,0],"fov_y_deg":"wide"})",
       "scene.camera.json", 1, "must be a number"},
      {"eye_is_target", obj, kMtl, R"({"eye":[0.5,0.5,0.5],"look_at":[0.5,0.5,0.5],"up":[0,1,0],"fov_y_deg":40})",
       "scene.camera.json", 1, "no view direction"},
      {"up_along_view", obj, kMtl, R"({"eye":[0.5,0.5,-2],"look_at":[0.5,0.5,0.5],"up":[0,0,1],"fov_y_deg":40})",
       "scene.camera.json", 1, "parallel to the view direction"},
      {"up_zero", obj, kMtl, R"({"eye":[0.5,0.5,-2],"look_at":[0.5,0.5,0.5],"up":[0,0,0],"fov_y_deg":40})",
       "scene.camera.json", 1, "zero vector"},
      {"eye_two_numbers", obj, kMtl, R"({"eye":[0.5,0.5],"look_at":[0.5,0.5,0.5],"up":[0,1,0],"fov_y_deg":40})",
       "scene.camera.json", 1, "array of 3 finite numbers"},
      {"eye_nan_literal", obj, kMtl, R"({"eye":[NaN,0.5,-2],"look_at":[0.5,0.5,0.5],"up":[0,1,0],"fov_y_deg":40})",
       "scene.camera.json", 1, "malformed JSON"},
      {"width_negative", obj, kMtl,
       R"({"eye":[0.5,0.5,-2],"look_at":[0.5,0.5,0.5],"up":[0,1,0],"fov_y_deg":40,"width":-5})",
       "scene.camera.json", 1, "[1, 16384] pixels"},
      {"camera_list_of_numbers", obj, kMtl, "[1,2,3]", "scene.camera.json", 0, "expected a JSON object"},
      {"camera_empty", obj, kMtl, "", "scene.camera.json", 1, "unexpected end of input"},
      {"camera_trailing_text", obj, kMtl,
       R"({"eye":[0.5,0.5,-2],"look_at":[0.5,0.5,0.5],"up":[0,1,0],"fov_y_deg":40} x)", "scene.camera.json", 1,
       "expected end of input"},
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

/// Files that are not what a command may read or write: FIFOs, folders and
/// devices as inputs, devices, folders, inputs of the same run and each other
/// as outputs, formats by extension. `{d}` stands for the test's folder.
struct BadFiles {
  const char* name;
  std::string args;
  int exit_code;
  const char* fragment;
};

void PrintTo(const BadFiles& b, std::ostream* os) { *os << b.name << ": penumbra " << b.args; }

std::vector<BadFiles> bad_files() {
  const std::string scene = "{d}/scene.obj", cam = " --camera {d}/scene.camera.json";
  return {
      {"scene_fifo", "mesh {d}/fifo.obj -o {d}/o.ply", 1, "is a FIFO (named pipe), not a regular file"},
      {"scene_folder", "mesh {d}/folder -o {d}/o.ply", 1, "is a folder"},
      {"scene_device", "mesh /dev/zero -o {d}/o.ply", 1, "is a device"},
      {"camera_fifo", "render " + scene + " -o {d}/o.exr --camera {d}/fifo.obj", 1, "FIFO"},
      {"camera_device", "render " + scene + " -o {d}/o.exr --camera /dev/zero", 1, "is a device"},
      {"lit_mesh_fifo", "render {d}/fifo.ply -o {d}/o.exr" + cam, 1, "FIFO"},
      {"compare_fifo", "compare {d}/fifo.ply {d}/fifo.ply", 1, "FIFO"},
      {"compare_folder", "compare {d}/folder {d}/folder", 1, "is a folder"},
      {"error_device", "error " + scene + " /dev/zero", 1, "is a device"},
      {"mtllib_fifo", "mesh {d}/pipe_mtl.obj -o {d}/o.ply", 1, "FIFO"},
      {"output_device", "mesh " + scene + " -o {d}/null.ply", 1, "is a device"},
      {"output_folder", "mesh " + scene + " -o {d}/folder.ply", 1, "is a folder"},
      {"output_folder_missing", "mesh " + scene + " -o {d}/nowhere/o.ply", 1, "does not exist"},
      {"report_over_scene", "mesh " + scene + " -o {d}/o.ply --report " + scene, 1, "also an input"},
      {"report_over_camera", "render " + scene + " -o {d}/o.exr --report {d}/scene.camera.json", 1, "also an input"},
      {"lit_mesh_over_input", "render {d}/old.ply -o {d}/o.exr --lit-mesh {d}/old.ply" + cam, 1, "also an input"},
      {"png_twice", "render " + scene + " -o {d}/o.png --png {d}/o.png", 1, "named by both -o and --png"},
      {"report_over_output", "mesh " + scene + " -o {d}/o.ply --report {d}/./o.ply", 1, "named by both"},
      {"diff_over_input", "compare {d}/a.png {d}/a.png --diff {d}/a.png", 1, "also an input"},
      {"lit_mesh_extension", "mesh " + scene + " -o {d}/o.obj", 2, ".ply, .glb, .gltf"},
      {"image_extension", "render " + scene + " -o {d}/o.jpg", 2, ".exr, .png"},
      {"png_extension", "render " + scene + " -o {d}/o.exr --png {d}/o.jpg", 2, ".png"},
      {"unknown_command", "rendr " + scene, 2, "'rendr' is not a command"},
  };
}

class CliBadFiles : public ::testing::TestWithParam<BadFiles> {};

/// Every file of the folder with its bytes (FIFOs and folders by name only).
std::map<std::string, std::string> snapshot(const std::filesystem::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    out[e.path().filename().string()] = e.is_regular_file() ? test::slurp(e.path().string()) : "(not a file)";
  return out;
}

TEST_P(CliBadFiles, RefusedAtOnceAndNothingChanges) {
  const BadFiles& b = GetParam();
  TempDir dir;
  dir.write("scene.obj", small_obj());
  dir.write("scene.mtl", kMtl);
  dir.write("scene.camera.json", kCamera);
  dir.write("pipe_mtl.obj", small_obj("fifo.obj"));
  dir.write("old.ply", "ply\nformat ascii 1.0\nelement vertex 0\nelement face 0\nend_header\n");
  dir.write("a.png", "");
  ASSERT_EQ(::mkfifo(dir.file("fifo.obj").c_str(), 0644), 0);
  ASSERT_EQ(::mkfifo(dir.file("fifo.ply").c_str(), 0644), 0);
  std::filesystem::create_directories(dir.file("folder"));
  std::filesystem::create_directories(dir.file("folder.ply"));
  std::filesystem::create_symlink("/dev/null", dir.file("null.ply"));
  std::string args = b.args;
  for (std::size_t at; (at = args.find("{d}")) != std::string::npos;) args.replace(at, 3, dir.path().string());
  const auto before = snapshot(dir.path());
  // Outside the folder: the run's own stdout and stderr must not count as
  // outputs. `timeout` turns a hang (a FIFO opened for reading) into a failure.
  TempDir logs;
  const std::string out = logs.file("out.txt"), err = logs.file("err.txt");
  const std::string cmd = "timeout 30 '" + std::string(PENUMBRA_EXE) + "' " + args + " >'" + out + "' 2>'" + err + "'";
  const int status = std::system(cmd.c_str());
  const int code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  const std::string stderr_text = test::slurp(err);
  EXPECT_NE(code, 124) << "hung (killed by timeout after 30 s)";
  EXPECT_EQ(code, b.exit_code) << stderr_text;
  EXPECT_TRUE(stderr_text.starts_with("penumbra: ")) << stderr_text;
  EXPECT_NE(stderr_text.find(b.fragment), std::string::npos) << stderr_text;
  EXPECT_EQ(snapshot(dir.path()), before) << "a refused run created, changed or removed a file";
}

INSTANTIATE_TEST_SUITE_P(All, CliBadFiles, ::testing::ValuesIn(bad_files()),
                         [](const auto& info) { return std::string(info.param.name); });

/// Flags out of their range or of the wrong kind: a usage error (exit 2)
/// naming the flag and what it allows, before any work; a size bound that
/// would make more elements than the limit: exit 1, with the fix.
std::vector<BadFiles> bad_flags() {
  const std::string mesh = "mesh {d}/scene.obj -o {d}/o.ply ", render = "render {d}/scene.obj -o {d}/o.exr ";
  return {
      {"max_edge_nan", mesh + "--max-edge nan", 2, "--max-edge: must be a finite number, not nan"},
      {"max_edge_negative", mesh + "--max-edge -1", 2, "--max-edge: must be above 0, not -1"},
      {"max_edge_zero", mesh + "--max-edge 0", 2, "--max-edge: must be above 0, not 0"},
      {"max_edge_word", mesh + "--max-edge abc", 2, "--max-edge: not a number: abc"},
      {"max_edge_tiny", mesh + "--max-edge 1e-300", 1, "use --max-edge"},
      {"tolerance_nan", mesh + "--tolerance nan", 2, "--tolerance: must be a finite number"},
      {"link_epsilon_negative", mesh + "--link-epsilon -1", 2, "--link-epsilon"},
      {"adaptive_negative", mesh + "--adaptive -1", 2, "--adaptive"},
      {"bounces_negative", mesh + "--bounces -2", 2, "--bounces: must be 0 or more, not -2"},
      {"threads_negative", mesh + "--threads -2", 2, "--threads: must be 0 or more, not -2"},
      {"visibility_samples_zero", mesh + "--visibility-samples 0", 2, "--visibility-samples"},
      {"light_samples_zero", mesh + "--light-samples 0", 2, "--light-samples"},
      {"vertices_zero", mesh + "--vertices 0", 2, "--vertices"},
      {"mesh_tolerance_nan", mesh + "--mesh-tolerance nan", 2, "--mesh-tolerance: must be a finite number"},
      {"solver_unknown", mesh + "--solver fast", 2, "fast not in {hierarchical,shooting,gathering}"},
      {"seed_negative", mesh + "--seed -1", 2, "-1"},
      {"flag_unknown", mesh + "--unknown-flag", 2, "--unknown-flag"},
      {"output_missing", "mesh {d}/scene.obj", 2, "--output is required"},
      {"scene_missing", "mesh", 2, "scene is required"},
      {"spp_zero", render + "--spp 0", 2, "--spp"},
      {"width_zero", render + "--width 0", 2, "--width"},
      {"exposure_nan", render + "--exposure nan", 2, "--exposure: must be a finite number"},
      {"exposure_negative", render + "--exposure -1", 2, "--exposure: must be above 0, not -1"},
  };
}

INSTANTIATE_TEST_SUITE_P(Flags, CliBadFiles, ::testing::ValuesIn(bad_flags()),
                         [](const auto& info) { return std::string(info.param.name); });

// What a scene exported from a DCC tool brings and Penumbra ignores or
// mishandles is said once per kind, and the run goes on.
TEST(Cli, WhatAnExportBringsIsWarnedOncePerKind) {
  TempDir dir;
  const std::string obj = "vn 0 1 0\nvn 0 -1 0\nvt 0 0\nvt 1 1\n" + small_obj();
  dir.write("scene.obj", obj);
  dir.write("scene.mtl", std::string(kMtl) + "Ks 0.5 0.5 0.5\nNs 20\nmap_Kd wood.png\nmap_Kd oak.png\n");
  const RunResult r = test::run_penumbra("mesh '" + dir.file("scene.obj") + "' -o '" + dir.file("o.ply") + "'", dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* kind : {"vertex normals (vn) are ignored", "texture coordinates (vt) are ignored",
                           "specular terms (Ks, Ns, illum) are ignored", "texture maps (map_...) are ignored"}) {
    std::size_t count = 0;
    for (std::size_t at = r.err.find(kind); at != std::string::npos; at = r.err.find(kind, at + 1)) ++count;
    EXPECT_EQ(count, 1u) << kind << " in:\n" << r.err;
  }
  EXPECT_NE(r.err.find(dir.file("scene.obj") + ":1: vertex normals"), std::string::npos) << r.err;
}

TEST(Cli, ALightFacingAwayIsNamedWithTheFix) {
  TempDir dir;
  std::string obj = small_obj();
  obj.replace(obj.find("f 5 6 7 8"), 9, "f 5 8 7 6");  // the light now faces up, away from the floor
  dir.write("scene.obj", obj);
  dir.write("scene.mtl", kMtl);
  const RunResult r = test::run_penumbra("mesh '" + dir.file("scene.obj") + "' -o '" + dir.file("o.ply") + "'", dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find(dir.file("scene.obj") + ":13: this light faces away from every surface"), std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("flip its normal"), std::string::npos) << r.err;
}

// MTL's one-value colours are grey (g = b = r), and a byte-order mark or an
// unused far vertex changes nothing.
TEST(Cli, GreyColoursByteOrderMarksAndUnusedVerticesReadAsMeant) {
  TempDir dir;
  const auto emitted = [&](const std::string& obj, const std::string& mtl) {
    dir.write("scene.obj", obj);
    dir.write("scene.mtl", mtl);
    const RunResult r = test::run_penumbra("mesh '" + dir.file("scene.obj") + "' -o '" + dir.file("o.ply") +
                                               "' --quiet --report '" + dir.file("r.json") + "'",
                                           dir);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return nlohmann::json::parse(test::slurp(dir.file("r.json")))["solver"]["emitted_rgb"];
  };
  const auto base = emitted(small_obj(), kMtl);
  EXPECT_EQ(emitted(small_obj(), "newmtl white\nKd 0.5\nnewmtl light\nKd 0\nKe 5\n"), base);
  EXPECT_EQ(emitted("\xEF\xBB\xBF" + small_obj(), "\xEF\xBB\xBF" + std::string(kMtl)), base);
  EXPECT_EQ(emitted(small_obj() + "v 1e12 0 0\n", kMtl), base);
}

// One colour encoding: re-rendering the lit mesh gives the PNG of the full
// pipeline pixel for pixel, and both images say how they were made.
TEST(Cli, ReRenderingTheLitMeshGivesThePngOfTheFullPipeline) {
  TempDir dir;
  const std::string obj = dir.write("scene.obj", small_obj()), cam = dir.write("scene.camera.json", kCamera);
  dir.write("scene.mtl", kMtl);
  ASSERT_EQ(test::run_penumbra("render '" + obj + "' -o '" + dir.file("a.png") + "' --lit-mesh '" +
                                   dir.file("lit.ply") + "' --quiet",
                               dir).exit_code,
            0);
  ASSERT_EQ(test::run_penumbra("render '" + dir.file("lit.ply") + "' -o '" + dir.file("b.exr") + "' --png '" +
                                   dir.file("b.png") + "' --camera '" + cam + "' --quiet",
                               dir).exit_code,
            0);
  const Image a = read_png(dir.file("a.png")), b = read_png(dir.file("b.png"));
  ASSERT_EQ(a.pixels.size(), b.pixels.size());
  for (std::size_t i = 0; i < a.pixels.size(); ++i)
    ASSERT_TRUE(a.pixels[i] == b.pixels[i]) << "pixel " << i;
  const std::string png = test::slurp(dir.file("b.png")), exr = test::slurp(dir.file("b.exr"));
  for (const char* key : {"Software", "penumbra:camera", "penumbra:camera_units", "penumbra:samples_per_pixel",
                          "penumbra:exposure"})
    EXPECT_NE(png.find(std::string("tEXt") + key), std::string::npos) << key;
  for (const char* key : {"penumbra:camera", "penumbra:display_exposure", "penumbra:pixels"})
    EXPECT_NE(exr.find(key), std::string::npos) << key;
  EXPECT_NE(png.find("\"fov_y_deg\": 40"), std::string::npos);
}

// A walkthrough's frames in one run: cameras from a JSON list and repeated
// --camera, numbered into the '#' run of -o; each frame is the image a run
// with that camera alone makes.
TEST(Cli, AWalkthroughRendersEveryFrameInOneRun) {
  TempDir dir;
  const std::string obj = dir.write("scene.obj", small_obj());
  dir.write("scene.mtl", kMtl);
  const std::string lit = dir.file("lit.ply");
  ASSERT_EQ(test::run_penumbra("mesh '" + obj + "' -o '" + lit + "' --quiet", dir).exit_code, 0);
  std::vector<std::string> single;
  std::string list = "[";
  for (int k = 0; k < 3; ++k) {
    const std::string cam = fmt_camera(k);
    single.push_back(dir.write("cam" + std::to_string(k) + ".json", cam));
    list += (k ? "," : "") + cam;
  }
  const std::string walk = dir.write("walk.json", list + "]");
  const RunResult r = test::run_penumbra("render '" + lit + "' -o '" + dir.file("f.##.png") + "' --camera '" + walk +
                                             "' --camera '" + single[0] + "' --quiet",
                                         dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (int k = 0; k < 4; ++k) {
    const std::string frame = dir.file("f.0" + std::to_string(k) + ".png");
    ASSERT_TRUE(std::filesystem::exists(frame)) << frame;
    ASSERT_EQ(test::run_penumbra("render '" + lit + "' -o '" + dir.file("one.png") + "' --camera '" +
                                     single[std::size_t(k % 3)] + "' --quiet",
                                 dir).exit_code,
              0);
    const Image a = read_png(frame), b = read_png(dir.file("one.png"));
    ASSERT_EQ(a.pixels.size(), b.pixels.size());
    EXPECT_TRUE(a.pixels == b.pixels) << "frame " << k;
  }
  const std::string bad = dir.write("bad.json", "[" + fmt_camera(0) + R"(,{"eye":[0,0,0],"look_at":[0,0,0],)"
                                                    R"("up":[0,1,0],"fov_y_deg":40}])");
  const RunResult e = test::run_penumbra("render '" + lit + "' -o '" + dir.file("g.png") + "' --camera '" + bad + "'", dir);
  EXPECT_EQ(e.exit_code, 1);
  EXPECT_NE(e.err.find("camera 2 of 2: "), std::string::npos) << e.err;
  EXPECT_FALSE(std::filesystem::exists(dir.file("g.0000.png"))) << "a refused walkthrough writes no frame";
}

// Running out of memory says so and what to do, not "std::bad_alloc" (nor
// blames a polygon): a 300 MB address space and an edge of 2 mm on the Cornell box.
TEST(Cli, OutOfMemoryIsSaidPlainly) {
  TempDir dir;
  const std::string cmd = "ulimit -v 300000; '" + std::string(PENUMBRA_EXE) + "' mesh '" +
                          test::source_path("scenes/cornell_box.obj") + "' -o '" + dir.file("o.ply") +
                          "' --quiet --max-edge 2 2>'" + dir.file("err.txt") + "'";
  const int status = std::system(("sh -c \"" + cmd + "\"").c_str());
  const std::string err = test::slurp(dir.file("err.txt"));
  EXPECT_EQ(WIFEXITED(status) ? WEXITSTATUS(status) : -1, 1) << err;
  EXPECT_NE(err.find("penumbra: out of memory"), std::string::npos) << err;
  EXPECT_NE(err.find("--max-edge"), std::string::npos) << err;
  EXPECT_FALSE(std::filesystem::exists(dir.file("o.ply")));
}

// Progress is information: one line per stage in a log at --log-level info,
// none at warning (which still shows warnings), none with --quiet.
TEST(Cli, ProgressFollowsTheLogLevel) {
  TempDir dir;
  const std::string obj = dir.write("scene.obj", small_obj());
  dir.write("scene.mtl", kMtl);
  const auto run = [&](const std::string& flags) {
    return test::run_penumbra("mesh '" + obj + "' -o '" + dir.file("o.ply") + "' " + flags, dir).err;
  };
  const std::string info = run(""), warning = run("--log-level warning"), quiet = run("--quiet");
  EXPECT_NE(info.find("100.0%"), std::string::npos) << info;
  EXPECT_EQ(info.find("  0.0%"), std::string::npos) << "a log gets the stage's line when it ends, not its steps";
  EXPECT_EQ(warning.find("100.0%"), std::string::npos) << warning;
  EXPECT_EQ(quiet.find("100.0%"), std::string::npos) << quiet;
}

// A long stage in a log (stderr not a terminal) writes a line with the
// percentage and the time left every log period, and its line at the end.
TEST(Cli, ALongStageWritesALineEveryPeriodToALog) {
  const bool was_quiet = quiet();
  set_quiet(false);
  testing::internal::CaptureStderr();
  {
    Progress p("long stage", 4, /*log_period=*/0.3);
    p.advance();  // at once: within the first period, no line
    std::this_thread::sleep_for(std::chrono::milliseconds(1100));
    p.advance();  // 2 of 4 after a second: a line, about 1 s left
    p.advance();  // within 100 ms of the last: not even looked at
  }
  const std::string err = testing::internal::GetCapturedStderr();
  set_quiet(was_quiet);
  EXPECT_EQ(err.find(" 25.0%"), std::string::npos) << err;
  EXPECT_TRUE(std::regex_search(err, std::regex("long stage          50\\.0%  [0-9]+ s left\n"))) << err;
  EXPECT_NE(err.find("long stage         100.0%"), std::string::npos) << err;
}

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

TEST(Cli, AnEdgeTooFineForAnyMachineIsRefusedAtOnce) {
  // 1e-4 on a unit-sized scene is about 10^8 elements (it hung), 1e-300 far
  // more (it crashed): both are refused before any work, naming the option
  // and the smallest edge that would run, with no output.
  TempDir dir;
  std::ofstream(dir.file("scene.obj")) << small_obj();
  std::ofstream(dir.file("scene.mtl")) << kMtl;
  for (const char* edge : {"1e-4", "1e-300"}) {
    const RunResult r = test::run_penumbra(
        "mesh '" + dir.file("scene.obj") + "' -o '" + dir.file("x.ply") + "' --mesh uniform --max-edge " + edge, dir);
    EXPECT_EQ(r.exit_code, 1) << edge;
    EXPECT_NE(r.err.find("penumbra: " + dir.file("scene.obj") + ": --max-edge"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("or more"), std::string::npos) << r.err;
  }
  EXPECT_FALSE(std::filesystem::exists(dir.file("x.ply")));
}

TEST(Cli, NonFiniteNumbersAreRefusedByName) {
  // NaN passes range checks (every comparison with it is false), infinity
  // passes "positive": each real-valued option must refuse both, name
  // itself, and leave no output.
  TempDir dir;
  const std::vector<std::pair<std::string, std::string>> options{
      {"mesh a.obj -o b.ply", "--max-edge"},           {"mesh a.obj -o b.ply", "--tolerance"},
      {"mesh a.obj -o b.ply", "--link-epsilon"},       {"mesh a.obj -o b.ply", "--adaptive-tolerance"},
      {"render a.obj -o b.exr", "--exposure"},         {"reference a.obj -o b.exr", "--exposure"},
      {"compare a.exr b.exr", "--diff-scale"},         {"mesh a.obj -o b.ply", "--mesh-tolerance"},
      {"mesh a.obj -o b.ply", "--exposure"}};
  for (const auto& [command, option] : options)
    for (const char* value : {"nan", "inf", "-inf"}) {
      const RunResult r = test::run_penumbra(command + " " + option + " " + value, dir);
      EXPECT_EQ(r.exit_code, 2) << command << " " << option << " " << value;
      EXPECT_NE(r.err.find(option), std::string::npos) << r.err;
    }
  EXPECT_FALSE(std::filesystem::exists(dir.file("b.ply")));
  EXPECT_FALSE(std::filesystem::exists(dir.file("b.exr")));
}

TEST(Cli, VertexBudgetsOutsideTheRangeAreRefused) {
  TempDir dir;
  for (const char* value : {"0", "-5", "1e9", "abc", "20000000"}) {
    const RunResult r = test::run_penumbra(std::string("mesh a.obj -o b.ply --vertices ") + value, dir);
    EXPECT_EQ(r.exit_code, 2) << value;
    EXPECT_NE(r.err.find("--vertices"), std::string::npos) << r.err;
  }
}

TEST(Cli, NegativeSeedsAreRefused) {
  // A seed is unsigned: -1 used to wrap silently to 2^64 - 1.
  TempDir dir;
  for (const char* command : {"reference a.obj -o b.exr", "error a.obj b.ply"}) {
    const RunResult r = test::run_penumbra(std::string(command) + " --seed -1", dir);
    EXPECT_EQ(r.exit_code, 2) << command;
    EXPECT_NE(r.err.find("--seed"), std::string::npos) << r.err;
  }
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
  // The report has the fixed keys (README.md, section 'File formats').
  std::ifstream in(report);
  std::stringstream ss;
  ss << in.rdbuf();
  for (const char* key : {"\"timings_s\"", "\"load\"", "\"mesh\"", "\"direct\"", "\"solve\"", "\"render\"",
                          "\"total\"", "\"counts\"", "\"polygons\"", "\"lights\"", "\"elements\"",
                          "\"vertices\"", "\"rays\"", "\"discontinuities\"", "\"d0\"", "\"d1\"", "\"d2\"",
                          "\"pairs\"", "\"culled\"", "\"unoccluded\"", "\"partial\"", "\"umbra\"",
                          "\"solver\"", "\"method\"", "\"iterations\"", "\"residual\"", "\"emitted\"",
                          "\"absorbed\"", "\"memory\"", "\"peak_MB\"", "\"per_polygon_kB\""})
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

// ---------------------------------------------------------------------------
// The README's synopsis against --help.

namespace penumbra {
namespace {

using Options = std::set<std::string>;

/// The lines of `text` between the line starting with `header` and the next
/// blank line.
std::vector<std::string> section(const std::string& text, const std::string& header) {
  std::vector<std::string> out;
  std::istringstream in(text);
  bool inside = false;
  for (std::string line; std::getline(in, line);) {
    if (inside && line.empty()) break;
    if (inside) out.push_back(line);
    inside = inside || line.rfind(header, 0) == 0;
  }
  return out;
}

/// The subcommands `penumbra --help` lists.
std::vector<std::string> subcommands(const TempDir& dir) {
  const RunResult r = test::run_penumbra("--help", dir);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  std::vector<std::string> out;
  const std::regex name(R"(^\s+([a-z][a-z0-9-]*)\s)");
  std::smatch m;
  for (const std::string& line : section(r.out, "Subcommands:"))
    if (std::regex_search(line, m, name)) out.push_back(m[1]);
  return out;
}

/// The long options of `penumbra NAME --help` (the first long name on each
/// line of its Options section), but --help, each with its short alias
/// ("-o" for "-o,--output") or "".
std::map<std::string, std::string> help_options(const std::string& command, const TempDir& dir) {
  const RunResult r = test::run_penumbra(command + " --help", dir);
  EXPECT_EQ(r.exit_code, 0) << command << ": " << r.err;
  std::map<std::string, std::string> out;
  const std::regex option(R"(^\s+(-[a-zA-Z],)?(--[a-z][a-z0-9-]*))");
  std::smatch m;
  for (const std::string& line : section(r.out, "Options:"))
    if (std::regex_search(line, m, option) && m[2] != "--help")
      out[m[2]] = m[1].matched ? m[1].str().substr(0, 2) : "";
  return out;
}

Options names(const std::map<std::string, std::string>& options) {
  Options out;
  for (const auto& [name, alias] : options) out.insert(name);
  return out;
}

/// The README's synopsis: the first ``` block after "## Command line", as
/// one entry per command (a line starting "penumbra NAME" and the indented
/// lines after it).
std::map<std::string, std::string> readme_synopsis() {
  const std::string readme = test::slurp(test::source_path("README.md"));
  const std::size_t heading = readme.find("\n## Command line");
  EXPECT_NE(heading, std::string::npos) << "README.md has no \"## Command line\" section";
  const std::size_t open = readme.find("```", heading == std::string::npos ? 0 : heading);
  const std::size_t body = readme.find('\n', open) + 1, close = readme.find("\n```", body);
  EXPECT_TRUE(open != std::string::npos && close != std::string::npos) << "no fenced synopsis after it";
  std::map<std::string, std::string> entries;
  std::istringstream in(readme.substr(body, close == std::string::npos ? 0 : close - body));
  const std::regex start(R"(^penumbra\s+([a-z][a-z0-9-]*))");
  std::smatch m;
  std::string* entry = nullptr;
  for (std::string line; std::getline(in, line);) {
    if (std::regex_search(line, m, start))
      entry = &entries[m[1]];
    else if (line.empty() || !std::isspace(static_cast<unsigned char>(line[0])))
      entry = nullptr;
    if (entry) *entry += line + "\n";
  }
  return entries;
}

/// The long options an entry names, a short alias standing for its long
/// option; "[mesh options]" stands for every option of `mesh`.
Options readme_options(const std::string& entry, const std::map<std::string, std::string>& help,
                       const Options& mesh_options) {
  Options out;
  const std::regex option(R"(--[a-z][a-z0-9-]*)");
  for (auto it = std::sregex_iterator(entry.begin(), entry.end(), option); it != std::sregex_iterator(); ++it)
    out.insert(it->str());
  for (const auto& [name, alias] : help)
    if (!alias.empty() && std::regex_search(entry, std::regex("(^|[\\s\\[])" + alias + "([\\s\\]]|$)")))
      out.insert(name);
  if (entry.find("[mesh options]") != std::string::npos) out.insert(mesh_options.begin(), mesh_options.end());
  out.erase("--help");
  return out;
}

/// Each option of `a` that `b` lacks, as a failure saying so.
void expect_subset(const Options& a, const Options& b, const std::string& command, const char* missing_from) {
  for (const std::string& o : a)
    if (!b.count(o)) ADD_FAILURE() << "penumbra " << command << ": " << o << " " << missing_from;
}

TEST(CliReadme, SynopsisListsExactlyTheOptionsOfHelp) {
  TempDir dir;
  const std::vector<std::string> commands = subcommands(dir);
  ASSERT_GE(commands.size(), 5u) << "penumbra --help lists no subcommands";
  Options mesh = names(help_options("mesh", dir));
  ASSERT_GT(mesh.size(), 10u);
  // "[mesh options]" is what meshes and solves; how the lit mesh is written is not part of it.
  for (const char* output_option : {"--exposure", "--camera", "--unit", "--up", "--simplify"})
    ASSERT_EQ(mesh.erase(output_option), 1u);
  const auto synopsis = readme_synopsis();
  for (const std::string& c : commands) {
    const auto entry = synopsis.find(c);
    if (entry == synopsis.end()) {
      ADD_FAILURE() << "penumbra " << c << " has no entry in README.md's synopsis";
      continue;
    }
    const auto help_with_aliases = help_options(c, dir);
    const Options help = names(help_with_aliases), readme = readme_options(entry->second, help_with_aliases, mesh);
    expect_subset(help, readme, c, "is in --help but not in README.md's synopsis");
    expect_subset(readme, help, c, "is in README.md's synopsis but not in --help");
  }
  for (const auto& [c, text] : synopsis)
    if (std::find(commands.begin(), commands.end(), c) == commands.end())
      ADD_FAILURE() << "README.md's synopsis has penumbra " << c << ", which penumbra --help does not list";
}

}  // namespace
}  // namespace penumbra
