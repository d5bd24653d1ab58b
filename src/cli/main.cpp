// penumbra: the command line (README.md, section 'Command line'). A thin layer over
// the pipeline; the only place that turns exceptions into exit codes.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <new>

#include <tbb/global_control.h>

#include "io/atomic_file.h"
#include "io/image.h"
#include "io/ply.h"
#include "pipeline/evaluate.h"
#include "pipeline/pipeline.h"
#include "render/path_tracer.h"
#include "render/renderer.h"
#include "scene/obj_loader.h"
#include "util/error.h"
#include "util/log.h"
#include "util/path.h"
#include "util/text_file.h"

namespace penumbra {
namespace {

struct CommonOptions {
  int threads = 0;
  bool quiet = false;
  std::string log_level = "info";
};

struct MeshCli {
  std::string mesh = "discontinuity";
  std::string direct = "exact";
  bool no_trim = false;
  bool eee = false;
  bool stats = false;
  std::string solver = "hierarchical";
  MeshCommandOptions opt;
  std::string report;
};

/// A real number that is finite: NaN passes CLI11's range checks (every
/// comparison with it is false) and infinity passes kPositive.
const CLI::Validator kFinite(
    [](std::string& text) -> std::string {
      double value = 0;
      if (!CLI::detail::lexical_cast(text, value)) return "not a number: " + text;
      return std::isfinite(value) ? std::string() : "must be a finite number, not " + text;
    },
    "FINITE");

/// A number above zero, or (kNonNegative) from zero up. CLI11's own
/// PositiveNumber and NonNegativeNumber are ranges up to the largest double,
/// which their message prints in full, 300 digits.
CLI::Validator sign_check(bool zero_allowed) {
  return CLI::Validator(
      [zero_allowed](std::string& text) -> std::string {
        double value = 0;
        if (!CLI::detail::lexical_cast(text, value)) return "not a number: " + text;
        if (value > 0 || (zero_allowed && value == 0)) return std::string();
        return std::string(zero_allowed ? "must be 0 or more" : "must be above 0") + ", not " + text;
      },
      zero_allowed ? "NONNEGATIVE" : "POSITIVE");
}
const CLI::Validator kPositive = sign_check(false), kNonNegative = sign_check(true);

/// A whole number without a sign: an unsigned option would otherwise take
/// "-1" as 2^64 - 1.
const CLI::Validator kUnsigned(
    [](std::string& text) -> std::string {
      return !text.empty() && text.find_first_not_of("0123456789") == std::string::npos
                 ? std::string()
                 : "must be a whole number from 0 up, not " + text;
    },
    "UNSIGNED");

void add_common(CLI::App& app, CommonOptions& c) {
  app.add_option("--threads", c.threads, "worker threads (0: all cores)")->check(kNonNegative);
  app.add_flag("--quiet", c.quiet, "no progress or info on stderr (warnings and errors still)");
  app.add_option("--log-level", c.log_level, "error|warning|info|debug")
      ->check(CLI::IsMember({"error", "warning", "info", "debug"}));
}

void add_mesh_options(CLI::App& app, MeshCli& m) {
  app.add_option("--mesh", m.mesh, "mesher: discontinuity (shadow boundaries as element edges) or uniform")
      ->check(CLI::IsMember({"discontinuity", "uniform"}));
  app.add_option("--direct", m.direct, "direct light where occluded: exact (backprojection) or sampled (rays)")
      ->check(CLI::IsMember({"exact", "sampled"}));
  app.add_flag("--no-trim", m.no_trim, "keep critical surfaces untrimmed by visibility");
  app.add_flag("--eee", m.eee,
               "also trace EEE surfaces (two occluder edges and a light edge) as polylines; off by default: "
               "they cost more vertices than they save");
  app.add_option("--adaptive", m.opt.adaptive_passes,
                 "passes of error-driven refinement of the discontinuity mesh (default 2; 0: none)")
      ->check(CLI::Range(0, 16));
  app.add_option("--adaptive-tolerance", m.opt.adaptive_tolerance,
                 "refine where interpolation misses exact direct light by this fraction of the receiver's peak")
      ->check(kFinite)->check(CLI::Range(1e-6, 1.0));
  app.add_flag("--stats", m.stats, "print per-stage counters on stderr");
  app.add_option("--vertices", m.opt.vertex_budget, "vertex budget over the scene, spent worst error first")
      ->check(kUnsigned)->check(CLI::Range(std::size_t(1), std::size_t(10000000)));
  app.add_option("--mesh-tolerance", m.opt.mesh_tolerance,
                 "refine until the estimated L1 error of direct light is at most this (relative)")
      ->check(kFinite)->check(CLI::Range(1e-6, 1.0));
  app.add_option("--max-edge", m.opt.max_edge, "longest element edge, scene units (default: size/24)")
      ->check(kFinite)->check(kPositive);
  app.add_option("--bounces", m.opt.solver.bounces, "indirect bounces (0: emission + direct only; default: converge)")
      ->check(kNonNegative);
  app.add_option("--tolerance", m.opt.solver.tolerance, "stop at this relative unshot energy")
      ->check(kFinite)->check(CLI::Range(1e-12, 1.0));
  app.add_option("--solver", m.solver,
                 "hierarchical (HSA91 links), shooting (progressive refinement) or gathering (Gauss-Seidel)")
      ->check(CLI::IsMember({"hierarchical", "shooting", "gathering"}));
  app.add_option("--link-epsilon", m.opt.solver.link_epsilon,
                 "hierarchical: refine links carrying more than this fraction of the reflected power")
      ->check(kFinite)->check(CLI::Range(1e-12, 1.0));
  app.add_option("--light-samples", m.opt.direct.light_samples,
                 "shadow rays per vertex and light where it may be occluded")
      ->check(CLI::Range(1, 1 << 20));
  app.add_option("--visibility-samples", m.opt.solver.visibility_samples,
                 "shadow rays per element pair where it may be occluded")
      ->check(CLI::Range(1, 1024));
  app.add_option("--report", m.report, "write the run's report as JSON");
}

MeshCommandOptions finish(MeshCli& m) {
  m.opt.mesh = m.mesh == "uniform" ? MeshMethod::uniform : MeshMethod::discontinuity;
  m.opt.solver.method = m.solver == "gathering"   ? SolverMethod::gathering
                        : m.solver == "shooting"  ? SolverMethod::shooting
                                                  : SolverMethod::hierarchical;
  m.opt.direct_method = m.direct == "sampled" ? DirectMethod::sampled : DirectMethod::exact;
  m.opt.trim_events = !m.no_trim;
  m.opt.eee_events = m.eee;
  return m.opt;
}

void apply_common(const CommonOptions& c) {
  set_quiet(c.quiet);
  const LogLevel level = c.log_level == "error"     ? LogLevel::error
                         : c.log_level == "warning" ? LogLevel::warning
                         : c.log_level == "debug"   ? LogLevel::debug
                                                    : LogLevel::info;
  set_log_level(level);
}

bool has_extension(const std::string& path, const char* ext) { return lower_extension(path) == ext; }

bool is_lit_mesh(const std::string& path) {
  return has_extension(path, ".ply") || has_extension(path, ".glb") || has_extension(path, ".gltf");
}

/// An input is a regular file within the size cap (check_files asks it of
/// every input before any work).
void require_readable(const std::string& path) {
  if (const std::string why = input_problem(path); !why.empty()) throw InputError(path, 0, why);
}

void print_stats(const LitScene& lit) {
  const auto& d = lit.discontinuities;
  const auto& p = lit.pairs;
  std::fprintf(stderr,
               "penumbra stats: mesh %s (max edge %.6g), direct %s\n"
               "  pairs: %zu total, %zu culled, %zu unoccluded, %zu partial, %zu umbra\n"
               "  traced segments: d0 %zu, d1 %zu, d2 %zu (of them EEE %zu; %zu pairs with 2+ occluders)\n"
               "  arrangement: %zu vertices, %zu faces, edges d0 %zu d1 %zu d2 %zu\n"
               "  mesh: %zu vertices, %zu triangles (%d adaptive passes, %zu points); rays %llu\n"
               "  seconds: events %.3f, arrangement %.3f, triangulation %.3f, mesh %.3f, direct %.3f, solve %.3f\n"
               "  solver: %s, %d iterations, residual %.3g\n",
               lit.mesh_method.c_str(), lit.max_edge, lit.direct_method.c_str(), p.total, p.culled,
               p.unoccluded, p.partial, p.umbra, d.traced[0], d.traced[1], d.traced[2], d.eee, d.eee_candidate_pairs,
               d.arrangement_vertices, d.arrangement_faces, d.arrangement_edges[0], d.arrangement_edges[1],
               d.arrangement_edges[2], lit.mesh.vertex_count(), lit.mesh.triangle_count(), lit.adaptive_passes_run,
               lit.adaptive_points,
               static_cast<unsigned long long>(lit.rays), d.events_s, d.arrangement_s, d.triangulation_s,
               lit.timings.mesh, lit.timings.direct, lit.timings.solve, lit.solve.method.c_str(),
               lit.solve.iterations, lit.solve.residual);
}

ReportInput report_of(const LitScene& lit, const std::string& command, int threads) {
  ReportInput r;
  r.lit = &lit;
  r.timings = lit.timings;
  r.polygons = lit.scene.polygons.size();
  r.vertices = lit.mesh.vertex_count();
  r.elements = lit.mesh.triangle_count();
  r.command = command;
  r.scene_path = lit.scene.path;
  r.threads = threads;
  return r;
}

struct RenderCli {
  std::string png, lit_out;
  bool wireframe = false;
  std::vector<std::string> cameras;  // each a camera or a JSON list of them: the frames
  int width = 0, height = 0, spp = RenderOptions{}.spp;
  double exposure = 0;
};

/// What an image says of itself, in its EXR attributes and PNG text chunks.
void describe(Image& img, const std::string& input, const CameraSpec& cam, int spp) {
  const auto vec = [](const Vec3& v) { return fmt::format("[{}, {}, {}]", v.x, v.y, v.z); };
  img.metadata = {
      {"Software", std::string("Penumbra ") + PENUMBRA_VERSION},
      {"penumbra:input", input},
      {"penumbra:camera", fmt::format(R"({{"eye": {}, "look_at": {}, "up": {}, "fov_y_deg": {}, "width": {}, "height": {}}})",
                                      vec(cam.eye), vec(cam.look_at), vec(cam.up), cam.fov_y_deg, cam.width, cam.height)},
      {"penumbra:camera_units", "those of the input's coordinates (an OBJ's or PLY's own; a Penumbra glTF's scene unit)"},
      {"penumbra:samples_per_pixel", std::to_string(spp)},
      {"penumbra:pixels", "linear radiance L = B / pi (W/m^2/sr) in the EXR; sRGB of clamp(exposure * L) in the PNG"}};
}

/// Frame k of n written at `path`: itself for one frame; otherwise its last
/// run of '#' replaced by k, zero-padded to the run's length ("walk.####.png"
/// gives walk.0000.png ...), or, without one, ".k" (4 digits at least)
/// before the extension.
std::string frame_path(const std::string& path, std::size_t k, std::size_t n) {
  if (n <= 1 || path.empty()) return path;
  const std::size_t end = path.find_last_of('#');
  if (end != std::string::npos) {
    const std::size_t begin = path.find_last_not_of('#', end) + 1;
    return path.substr(0, begin) + fmt::format("{:0{}}", k, end - begin + 1) + path.substr(end + 1);
  }
  const std::filesystem::path p(path);
  return (p.parent_path() / (p.stem().string() + fmt::format(".{:04}", k) + p.extension().string())).string();
}

/// `-o` as EXR or, by its extension, as PNG; then --png; frame k of n.
void write_images(const std::string& out, const RenderCli& r, Image img, const std::string& input,
                  const CameraSpec& cam, int spp, std::size_t k = 0, std::size_t n = 1) {
  const double exposure = r.exposure > 0 ? r.exposure : auto_exposure(img.pixels);
  describe(img, input, cam, spp);
  for (const std::string& pattern : {out, r.png}) {
    const std::string path = frame_path(pattern, k, n);
    if (path.empty()) continue;
    if (has_extension(path, ".png")) {
      write_png(path, img, exposure);  // which records the exposure of its bytes
      continue;
    }
    Image exr = img;
    exr.metadata.emplace_back("penumbra:display_exposure", fmt::format("{}", exposure));
    write_exr(path, exr);
    log_info("wrote {}", path);
  }
}

int cmd_reference(const std::string& input, const std::string& out, const RenderCli& r,
                  PathTracerOptions pt) {
  const std::vector<CameraSpec> cams = resolve_cameras(input, r.cameras, r.width, r.height);
  const Scene scene = load_obj(input);
  const auto bvh = build_scene_visibility(scene);
  OutputGroup outputs;
  for (std::size_t k = 0; k < cams.size(); ++k) {
    const Image img = path_trace(scene, *bvh, PinholeCamera(cams[k], cams[k].width, cams[k].height), pt);
    write_images(out, r, img, input, cams[k], pt.spp, k, cams.size());
  }
  outputs.commit();
  return 0;
}

struct CompareCli {
  std::string diff;
  double diff_scale = 0.1;
};

int cmd_compare(const std::string& a, const std::string& b, const CompareCli& c) {
  const Image ia = read_image(a), ib = read_image(b);
  if (ia.width != ib.width || ia.height != ib.height)
    throw InputError(a, 0, fmt::format("is {}x{} but {} is {}x{}", ia.width, ia.height, b, ib.width, ib.height));
  double sa = 0, sb = 0;
  for (std::size_t i = 0; i < ia.pixels.size(); ++i) {
    sa += double(ia.pixels[i].sum());
    sb += double(ib.pixels[i].sum());
  }
  std::printf("mean_relative_error %.6f\n", mean_relative_error(ia, ib));
  std::printf("mean_relative_error_8x8_blocks %.6f\n",
              mean_relative_error(downsample(ia, 8), downsample(ib, 8)));
  std::printf("mean_ratio %.6f\n", sb > 0 ? sa / sb : 0.0);
  const BlockError worst = worst_block_error(ia, ib, 8);
  std::printf("worst_8x8_block %.6f at %d %d\n", worst.relative, worst.x, worst.y);
  if (!c.diff.empty()) {
    write_png(c.diff, relative_difference_image(ia, ib, c.diff_scale), 1.0);
    log_info("wrote {} (red: {} brighter, blue: darker; full at {:g} relative, yellow/cyan beyond)", c.diff, a,
             c.diff_scale);
  }
  return 0;
}

// `penumbra error`: the lit mesh's reconstruction error against exact direct
// light (src/pipeline/evaluate.h).
struct ErrorCli {
  EvaluateOptions opt;
  std::string json;
};

int cmd_error(const std::string& scene_path, const std::string& lit_path, const ErrorCli& e) {
  const Scene scene = load_obj(scene_path);
  const Mesh lit = read_ply(lit_path);
  const Evaluation ev = evaluate_lit_mesh(scene, lit, lit_path, e.opt);
  if (!e.json.empty()) write_evaluation(e.json, ev, scene_path, lit_path, e.opt);
  std::printf("%s\n", evaluation_summary(ev).c_str());
  return 0;
}

/// Every subcommand's options, as CLI11 fills them.
struct Cli {
  CommonOptions common;
  MeshCli mesh;
  RenderCli render;
  PathTracerOptions pt;
  CompareCli compare;
  ErrorCli error;
  LitMeshOutput lit;
  std::string lit_camera;  // mesh --camera: the glTF's camera
  double simplify = 0;     // mesh --simplify: the decimation's bound (0: none)
  int svg_polygon = 0;
  std::string input, output, other;
};

int cmd_mesh(Cli& c) {
  Timer total;
  LitMeshOutput out = c.lit;
  if (lit_mesh_format(c.output) != LitMeshFormat::ply) out.camera = find_camera(c.input, c.lit_camera);
  LitScene lit = run_mesh_stage(c.input, finish(c.mesh));
  if (c.mesh.stats) print_stats(lit);
  if (c.simplify > 0) {
    SimplifyResult s = simplify_lit_mesh(lit, c.simplify);
    lit.simplified = {c.simplify, s.triangles_before, s.worst};
    lit.mesh = std::move(s.mesh);
  }
  OutputGroup outputs;
  write_lit_mesh(c.output, lit, out);
  lit.timings.total = total.seconds();
  if (!c.mesh.report.empty()) write_report(c.mesh.report, report_of(lit, "mesh", c.common.threads));
  outputs.commit();
  log_info("wrote {}", c.output);
  return 0;
}

/// Every frame of the walkthrough from `mesh`, its seconds into `render_s`;
/// `lit` (when the scene was solved in this run) gives --wireframe the shadow boundaries.
void render_frames(const Cli& c, const Mesh& mesh, const std::vector<CameraSpec>& cams, double& render_s,
                   const LitScene* lit = nullptr) {
  Timer bvh_time;
  const auto bvh = build_mesh_visibility(mesh);  // once for every frame
  render_s += bvh_time.seconds();
  const std::vector<WireEdge> wires = c.render.wireframe ? wire_edges(mesh, lit) : std::vector<WireEdge>{};
  for (std::size_t k = 0; k < cams.size(); ++k) {
    Timer frame;
    Image img = render_lit_mesh(mesh, *bvh, cams[k], c.render.spp);
    if (c.render.wireframe) overlay_wireframe(img, *bvh, cams[k], wires);
    const double seconds = frame.seconds();
    render_s += seconds;
    write_images(c.output, c.render, img, c.input, cams[k], c.render.spp, k, cams.size());
    if (cams.size() > 1) log_info("frame {} of {} in {:.2f} s", k + 1, cams.size(), seconds);
  }
}

/// `render LIT.ply|glb|gltf`: re-render a preprocessed mesh, no solve (walkthroughs).
int render_lit_file(const Cli& c, const std::vector<CameraSpec>& cams) {
  Timer total;
  Timings t;
  Timer load;
  const Mesh mesh = read_lit_mesh(c.input);
  t.load = load.seconds();
  OutputGroup outputs;
  render_frames(c, mesh, cams, t.render);
  t.total = total.seconds();
  if (!c.mesh.report.empty()) {
    ReportInput ri;
    ri.timings = t;
    ri.vertices = mesh.vertex_count();
    ri.elements = mesh.triangle_count();
    ri.command = "render";
    ri.scene_path = c.input;
    ri.threads = c.common.threads;
    write_report(c.mesh.report, ri);
  }
  outputs.commit();
  return 0;
}

int cmd_render(Cli& c) {
  Timer total;
  const std::vector<CameraSpec> cams = resolve_cameras(c.input, c.render.cameras, c.render.width, c.render.height);
  if (is_lit_mesh(c.input)) return render_lit_file(c, cams);
  LitScene lit = run_mesh_stage(c.input, finish(c.mesh));
  if (c.mesh.stats) print_stats(lit);
  OutputGroup outputs;
  render_frames(c, lit.mesh, cams, lit.timings.render, &lit);
  if (!c.render.lit_out.empty()) {
    LitMeshOutput out = c.lit;
    out.camera = cams.front();
    write_lit_mesh(c.render.lit_out, lit, out);
  }
  lit.timings.total = total.seconds();
  if (!c.mesh.report.empty()) write_report(c.mesh.report, report_of(lit, "render", c.common.threads));
  outputs.commit();
  return 0;
}

/// A path whose extension (in any case) is one of `allowed`: an output's
/// format follows its extension, and one Penumbra does not write is refused
/// before any work is done.
CLI::Validator extension_in(std::vector<std::string> allowed) {
  std::string names;
  for (const auto& e : allowed) names += (names.empty() ? "" : ", ") + e;
  return CLI::Validator(
      [allowed, names](std::string& path) -> std::string {
        if (std::find(allowed.begin(), allowed.end(), lower_extension(path)) != allowed.end()) return {};
        return path + ": the format follows the extension, which must be " + names;
      },
      names);
}

/// --exposure, --unit and --up of a lit mesh's output.
void add_lit_mesh_options(CLI::App& cmd, LitMeshOutput& o) {
  cmd.add_option("--unit", o.unit, "glTF: the scene's unit, m|cm|mm|km|in|ft (default: guessed from its size)")
      ->check(CLI::IsMember({"m", "cm", "mm", "km", "in", "ft"}));
  cmd.add_option("--up", o.up, "glTF: the scene's up axis, y|z (default: guessed from the camera or lights)")
      ->check(CLI::IsMember({"y", "z"}));
}

/// A subcommand reading one input (positional) and writing `-o OUTPUT`.
CLI::App* add_command(CLI::App& app, Cli& c, const std::string& name, const std::string& description,
                      const std::string& input, const std::string& input_description,
                      const std::string& output_description) {
  auto* cmd = app.add_subcommand(name, description);
  cmd->add_option(input, c.input, input_description)->required();
  cmd->add_option("-o,--output", c.output, output_description)->required();
  return cmd;
}

CLI::App* add_mesh_command(CLI::App& app, Cli& c) {
  auto* mesh = add_command(app, c, "mesh", "mesh and solve a scene, write the lit mesh (PLY or glTF)", "scene",
                           "SCENE.obj", "LIT.ply, LIT.glb or LIT.gltf (the format follows the extension)");
  mesh->get_option("--output")->check(extension_in({".ply", ".glb", ".gltf"}));
  mesh->add_option("--exposure", c.lit.exposure, "viewer colours' exposure (default: automatic)")
      ->check(kFinite)->check(kPositive);
  mesh->add_option("--simplify", c.simplify,
                   "decimate the lit mesh, keeping the light within this fraction of its solved value (e.g. 0.02)")
      ->check(kFinite)->check(CLI::Range(1e-6, 1.0));
  mesh->add_option("--camera", c.lit_camera, "glTF: camera JSON written as its camera (default: SCENE.camera.json)");
  add_lit_mesh_options(*mesh, c.lit);
  add_mesh_options(*mesh, c.mesh);
  add_common(*mesh, c.common);
  return mesh;
}

/// --camera, --width, --height and --png, shared by render and reference.
void add_image_options(CLI::App& cmd, RenderCli& r) {
  cmd.get_option("--output")->check(extension_in({".exr", ".png"}));
  cmd.add_option("--png", r.png, "also write a tone-mapped sRGB PNG")->check(extension_in({".png"}));
  cmd.add_option("--camera", r.cameras,
                 "camera JSON, or a JSON list of cameras; repeat for more frames, written as -o with each "
                 "'#' run (or .NNNN) numbered (default: SCENE.camera.json)")
      ->allow_extra_args(false);
  cmd.add_option("--width", r.width, "image width")->check(CLI::Range(1, 16384));
  cmd.add_option("--height", r.height, "image height")->check(CLI::Range(1, 16384));
}

CLI::App* add_render_command(CLI::App& app, Cli& c) {
  auto* render = add_command(app, c, "render", "full pipeline (SCENE.obj) or re-render (LIT.ply) to an image", "input", "SCENE.obj or LIT.ply|glb|gltf", "IMAGE.exr (linear radiance) or IMAGE.png (sRGB)");
  add_image_options(*render, c.render);
  render->add_option("--spp", c.render.spp, "samples per pixel, stratified (default 16)")
      ->check(CLI::Range(1, 65536));
  render->add_option("--exposure", c.render.exposure, "PNG exposure (default: automatic)")
      ->check(kFinite)->check(kPositive);
  render->add_flag("--wireframe", c.render.wireframe,
                   "draw the element edges over the image, shadow boundaries by kind (D0 red, D1 blue, D2 green)");
  render->add_option("--lit-mesh", c.render.lit_out, "also write the lit mesh (PLY or glTF, by the extension)")
      ->check(extension_in({".ply", ".glb", ".gltf"}));
  add_lit_mesh_options(*render, c.lit);
  add_mesh_options(*render, c.mesh);
  add_common(*render, c.common);
  return render;
}

CLI::App* add_reference_command(CLI::App& app, Cli& c) {
  auto* ref = add_command(app, c, "reference", "path-traced reference image of a diffuse scene", "scene", "SCENE.obj", "REF.exr or REF.png");
  add_image_options(*ref, c.render);
  ref->add_option("--spp", c.pt.spp, "samples per pixel (default 256)")->check(CLI::Range(1, 1 << 24));
  ref->add_option("--seed", c.pt.seed, "random seed")->check(kUnsigned);
  ref->add_option("--exposure", c.render.exposure, "PNG exposure (default: automatic)")
      ->check(kFinite)->check(kPositive);
  add_common(*ref, c.common);
  return ref;
}

CLI::App* add_svg_command(CLI::App& app, Cli& c) {
  auto* svg = add_command(app, c, "svg", "draw one polygon's mesh and shadow boundaries as SVG", "scene", "SCENE.obj", "OUT.svg");
  svg->add_option("--polygon", c.svg_polygon, "polygon index (as in the report and --stats)")->required();
  add_mesh_options(*svg, c.mesh);
  add_common(*svg, c.common);
  return svg;
}

CLI::App* add_compare_command(CLI::App& app, Cli& c) {
  auto* cmp = app.add_subcommand("compare", "mean relative error of image A against reference B (EXR, or PNG as sRGB)");
  cmp->add_option("a", c.input, "A.exr or A.png")->required();
  cmp->add_option("reference", c.other, "B.exr or B.png")->required();
  cmp->add_option("--diff", c.compare.diff, "also write a false-colour relative-difference PNG");
  cmp->add_option("--diff-scale", c.compare.diff_scale, "relative difference shown at full colour (default 0.1)")
      ->check(kFinite)->check(kPositive);
  return cmp;
}

CLI::App* add_error_command(CLI::App& app, Cli& c) {
  auto* err = app.add_subcommand("error", "reconstruction error of a lit mesh against exact direct light");
  err->add_option("scene", c.input, "SCENE.obj")->required();
  err->add_option("lit", c.other, "LIT.ply (made from SCENE.obj, best with --bounces 0)")->required();
  err->add_option("--points", c.error.opt.points, "random points, spread by area over the receivers")
      ->check(CLI::Range(1, 100000000));
  err->add_option("--seed", c.error.opt.seed, "random seed of the points")->check(kUnsigned);
  err->add_option("--json", c.error.json, "also write the figures as JSON");
  err->add_flag("--direct-only", c.error.opt.direct_only, "sample only receivers some light reaches directly");
  add_common(*err, c.common);
  return err;
}

int cmd_svg(Cli& c) {
  MeshCommandOptions o = finish(c.mesh);
  o.solver.bounces = 0;  // the drawing needs the mesh, not the solution
  const LitScene lit = run_mesh_stage(c.input, o);
  write_receiver_svg(c.output, lit, c.svg_polygon);
  return 0;
}

/// " mesh" when the mesh command was chosen (or failed to parse); "" for the top level.
std::string chosen_command(const CLI::App& app) {
  for (const CLI::App* sub : app.get_subcommands()) return " " + sub->get_name();
  return "";
}

/// Whether two paths name one file (the same inode, or the same path once
/// resolved, for files that do not exist yet).
bool same_file(const std::string& a, const std::string& b) {
  std::error_code ec1, ec2;
  if (std::filesystem::equivalent(a, b, ec1)) return true;
  return std::filesystem::weakly_canonical(a, ec1) == std::filesystem::weakly_canonical(b, ec2) && !ec1 && !ec2;
}

/// Before any work: every input readable, every output writable, no output
/// naming an input or another output. `outputs` pairs a flag with its path.
void check_files(const std::vector<std::string>& inputs,
                 const std::vector<std::pair<std::string, std::string>>& outputs) {
  for (const std::string& in : inputs) require_readable(in);
  for (std::size_t i = 0; i < outputs.size(); ++i) {
    const auto& [flag, path] = outputs[i];
    if (const std::string why = output_problem(path); !why.empty()) throw InputError(path, 0, flag + ": " + why);
    for (const std::string& in : inputs)
      if (same_file(path, in))
        throw InputError(path, 0, flag + ": is also an input of this run (" + in + "), which it would replace");
    for (std::size_t j = 0; j < i; ++j)
      if (same_file(path, outputs[j].second))
        throw InputError(path, 0, "named by both " + outputs[j].first + " and " + flag + "; give each output its own file");
  }
}

/// The files the chosen command reads and writes, checked with check_files.
void check_command_files(const CLI::App& app, const Cli& c) {
  const std::string command = chosen_command(app);
  std::vector<std::string> inputs = {c.input};
  if (command == " compare" || command == " error") inputs.push_back(c.other);
  std::vector<std::string> cameras = command == " mesh" ? std::vector<std::string>{} : c.render.cameras;
  if (command == " mesh" && !c.lit_camera.empty()) cameras.push_back(c.lit_camera);
  for (const std::string& cam : cameras) inputs.push_back(cam);
  if (cameras.empty())
    if (auto beside = camera_beside(c.input)) inputs.push_back(*beside);
  std::vector<std::pair<std::string, std::string>> outputs;
  const auto add = [&](const char* flag, const std::string& path) {
    if (!path.empty()) outputs.emplace_back(flag, path);
  };
  if (command != " compare" && command != " error") add("-o", c.output);
  if (command == " render" || command == " reference") add("--png", c.render.png);
  if (command == " render") add("--lit-mesh", c.render.lit_out);
  if (command == " mesh" || command == " render") add("--report", c.mesh.report);
  if (command == " compare") add("--diff", c.compare.diff);
  if (command == " error") add("--json", c.error.json);
  check_files(inputs, outputs);
}

int run(int argc, char** argv) {
  CLI::App app{"Penumbra: discontinuity-meshing radiosity preprocessor"};
  app.set_version_flag("--version", std::string("penumbra ") + PENUMBRA_VERSION);
  app.require_subcommand(1);
  Cli c;
  auto* mesh = add_mesh_command(app, c);
  auto* render = add_render_command(app, c);
  auto* ref = add_reference_command(app, c);
  auto* svg = add_svg_command(app, c);
  add_compare_command(app, c);
  auto* err = add_error_command(app, c);
  std::string names;
  bool known = false;
  for (const CLI::App* sub : app.get_subcommands({})) {
    names += (names.empty() ? "" : ", ") + sub->get_name();
    known = known || (argc > 1 && sub->get_name() == argv[1]);
  }
  if (argc > 1 && argv[1][0] != '-' && !known) {
    std::fprintf(stderr, "penumbra: '%s' is not a command; the commands are %s (penumbra --help)\n", argv[1],
                 names.c_str());
    return 2;
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help, --version
    std::fprintf(stderr, "penumbra: %s\npenumbra: run 'penumbra%s --help' for the options\n", e.what(),
                 chosen_command(app).c_str());
    return 2;
  }
  apply_common(c.common);
  check_command_files(app, c);
  std::unique_ptr<tbb::global_control> threads;
  if (c.common.threads > 0)
    threads = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                    std::size_t(c.common.threads));
  if (*mesh) return cmd_mesh(c);
  if (*render) return cmd_render(c);
  if (*ref) return cmd_reference(c.input, c.output, c.render, c.pt);
  if (*err) return cmd_error(c.input, c.other, c.error);
  if (*svg) return cmd_svg(c);
  return cmd_compare(c.input, c.other, c.compare);
}

}  // namespace
}  // namespace penumbra

int main(int argc, char** argv) {
  try {
    return penumbra::run(argc, argv);
  } catch (const penumbra::InputError& e) {
    std::fprintf(stderr, "penumbra: %s\n", e.what());
    return 1;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr,
                 "penumbra: out of memory: the run needs more than this machine can give; a coarser mesh "
                 "(a larger --max-edge, or --vertices N) needs less\n");
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "penumbra: %s\n", e.what());
    return 1;
  }
}
