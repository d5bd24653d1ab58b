// The image as accurate as the mesh: the light at contacts (a box standing on
// a floor) against the path tracer, the hierarchical solve's energy against
// the dense one, and the renderer's sampling and image metrics.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "geometry/mesh_locator.h"
#include "io/image.h"
#include "pipeline/pipeline.h"
#include "render/path_tracer.h"
#include "render/renderer.h"
#include "scene/obj_loader.h"
#include "support/ratchet.h"
#include "support/run.h"
#include "util/random.h"
#include "visibility/visibility.h"

namespace penumbra {
namespace {

/// A point of the foot strip of a vertical face: the part of the face below
/// `fraction` of its height, above its lowest edge.
struct Strip {
  int polygon = -1;
  Vec3 a, b;        // the face's bottom edge
  Vec3 up;          // unit, along the face
  double height = 0;  // of the strip
};

/// The foot strips of every vertical polygon that stands on the floor (its
/// lowest edge at y = 0): 10 % of the face's height.
std::vector<Strip> foot_strips(const Scene& s, double fraction) {
  std::vector<Strip> out;
  for (std::size_t p = 0; p < s.polygons.size(); ++p) {
    const ScenePolygon& poly = s.polygons[p];
    if (std::abs(poly.normal.y) > 1e-6 || poly.bounds.lo.y > 1e-9) continue;
    Strip st{int(p), {}, {}, {0, 1, 0}, fraction * (poly.bounds.hi.y - poly.bounds.lo.y)};
    for (std::size_t k = 0; k < poly.vertices.size(); ++k) {
      const Vec3 &x = poly.vertices[k], &y = poly.vertices[(k + 1) % poly.vertices.size()];
      if (std::abs(x.y) < 1e-9 && std::abs(y.y) < 1e-9) st.a = x, st.b = y;
    }
    if (distance(st.a, st.b) > 0) out.push_back(st);
  }
  return out;
}

/// Mean B over the strip: the lit mesh's interpolant and the path tracer's
/// radiance leaving the same seeded points (B = pi L, by a ray aimed at the
/// point along the face's normal).
struct StripMeans {
  double mesh = 0, traced = 0;
};
StripMeans strip_means(const LitScene& lit, const Strip& st, int points) {
  const Scene& s = lit.scene;
  const ScenePolygon& poly = s.polygons[std::size_t(st.polygon)];
  std::vector<int> tris;
  for (std::size_t t = 0; t < lit.mesh.triangle_count(); ++t)
    if (lit.mesh.triangle_polygon[t] == st.polygon) tris.push_back(int(t));
  const MeshLocator locator(lit.mesh, Frame::from_polygon(poly.vertices), tris);
  const auto bvh = build_scene_visibility(s);
  const PathTracer tracer(s, *bvh, {});
  Rng rng(0x57e1 + std::uint64_t(st.polygon));
  StripMeans m;
  for (int i = 0; i < points; ++i) {
    const Vec3 x = st.a + (st.b - st.a) * rng.uniform() + st.up * (st.height * rng.uniform());
    const MeshLocator::Hit hit = locator.locate(x, HUGE_VAL);
    for (int k = 0; k < 3; ++k)
      m.mesh += double(lit.mesh.radiosity[std::size_t(lit.mesh.triangles[std::size_t(hit.triangle)][std::size_t(k)])].r) *
                hit.l[k];
    const Ray ray{x + poly.normal * (1e-3 * s.size()), poly.normal * -1.0, 0, HUGE_VAL};
    m.traced += kPi * tracer.radiance(ray, rng).r;
  }
  m.mesh /= points;
  m.traced /= points;
  return m;
}

TEST(ContactLight, FootStripsOfABoxMatchThePathTracer) {
  MeshCommandOptions o;
  const LitScene lit = run_mesh_stage(test::source_path("scenes/box_on_floor.obj"), o);
  const auto strips = foot_strips(lit.scene, 0.1);
  ASSERT_EQ(strips.size(), 4u) << "the box's four sides stand on the floor";
  double worst = 0;
  for (const Strip& st : strips) {
    const StripMeans m = strip_means(lit, st, 20000);
    const double e = std::abs(m.mesh - m.traced) / m.traced;
    std::printf("[ contact  ] side %d: foot strip mean B %.4f, path tracer %.4f (%+.1f %%)\n", st.polygon, m.mesh,
                m.traced, 100 * (m.mesh / m.traced - 1));
    worst = std::max(worst, e);
  }
  // Measured 0.104 (the shadowed sides, too bright) once contacts were cut,
  // graded and refined (without that the shadowed sides' feet were 28 %
  // dark); 0.048 once pairs across a contact line refine by their factor;
  // 0.054 (side 5 at -5.4 %, was +4.8 %) once leaves send their direct
  // light's slope, which undid one of two errors that cancelled: the
  // vertices on the line took the mean of the partner's nearest leaf,
  // brighter than its limit there (side 4's line twice the path tracer's),
  // and the linear elements from the line to the first grading row (5.6 %
  // of the height) under-run the concave profile above it by 13-25 %.
  // 0.040 with the contact band (the line's values within 3 %) and two
  // finer rows (1.4 % of the height); 0.0225 once the band quarters a near
  // leaf once instead of twice (the four strips -1.5, -0.1, -1.7, -2.3 %;
  // the same over three seeds of the links' rays); 0.0191 once it takes the
  // leaves within three of their radii, not two: the target.
  EXPECT_LE(worst, 0.02) << "worst foot strip against the path tracer";
}

/// The worst departure of a row's mean from the reference's, over the rows
/// of the middle three quarters of the image's width.
double worst_row(const Image& img, const Image& ref) {
  double worst = 0;
  for (int y = 0; y < ref.height; ++y) {
    double a = 0, b = 0;
    for (int x = ref.width / 8; x < ref.width - ref.width / 8; ++x) {
      a += double(img.at(x, y).sum());
      b += double(ref.at(x, y).sum());
    }
    EXPECT_GT(b, 0) << "row " << y << " of the reference is black";
    worst = std::max(worst, std::abs(a / b - 1));
  }
  return worst;
}

TEST(ContactLight, TheCornellShortBlocksFootAgainstThePathTracer) {
  // Close up on the foot of the short block's front face, which faces away
  // from the light: the face above, the floor (in the block's shadow) below,
  // the contact line across the middle, lit by indirect light alone. At
  // this scale (a pixel is about 1 mm) the band along the line is a few
  // rows: rows average 96 pixels, so the 1,024-spp reference's noise is
  // about 1 % a row.
  const std::string path = test::source_path("scenes/cornell_box.obj");
  const Scene scene = load_obj(path);
  CameraSpec spec;
  spec.eye = {210, 70, -150};
  spec.look_at = {210, 15, 89};
  spec.fov_y_deg = 14;
  spec.width = 128;
  spec.height = 64;
  const auto bvh = build_scene_visibility(scene);
  PathTracerOptions pt;
  pt.spp = 1024;
  const Image ref = path_trace(scene, *bvh, PinholeCamera(spec, spec.width, spec.height), pt);
  const LitScene lit = run_mesh_stage(path, MeshCommandOptions{});
  const Image img = render_lit_mesh(lit.mesh, spec, 16);
  const double row = worst_row(img, ref);
  const BlockError block = worst_block_error(img, ref, 8);
  std::printf("[ contact  ] Cornell short block's foot: worst row %.4f, worst 8 x 8 block %.4f at (%d, %d)\n", row,
              block.relative, block.x, block.y);
  // Measured 0.224 and 0.342 until leaves' light took its direct slope,
  // 0.214 and 0.326 then (the rows along the line 14-21 % too bright), 0.069
  // and 0.136 with the contact band, which takes the light of leaves beside
  // a point from the partner's display mesh (the band along the line 3-7 %
  // bright). Both figures scatter with the seed of the links' shadow rays
  // (4 a link): over four seeds 0.064-0.079 and 0.131-0.150; with the band
  // taking the leaves within three of their radii, 0.052-0.055 and
  // 0.125-0.132. The ratchets stand at the top of that range.
  test::ratchet_at_most("Cornell short block's foot, worst row against the path tracer", row, 0.055, 1.15, 0.05);
  test::ratchet_at_most("Cornell short block's foot, worst 8 x 8 block against the path tracer", block.relative, 0.132,
                        1.15, 0.05);
}

/// Absorbed power of the default hierarchical solve against the dense
/// gathering solve on the same mesh.
double absorbed_ratio(const std::string& scene, double edge_fraction) {
  MeshCommandOptions o;
  const Scene s = load_obj(test::source_path(scene));
  o.max_edge = s.size() * edge_fraction;
  o.adaptive_passes = 0;
  const LitScene h = run_mesh_stage(s, o);
  o.solver.method = SolverMethod::gathering;
  const LitScene g = run_mesh_stage(s, o);
  return h.solve.absorbed.mean() / g.solve.absorbed.mean();
}

TEST(HierarchicalEnergy, AbsorbedMatchesTheDenseGathering) {
  const double cornell = absorbed_ratio("scenes/cornell_box.obj", 1.0 / 12);
  const double table = absorbed_ratio("scenes/table_room.obj", 1.0 / 12);
  // 0.28 % and 0.13 % while elements straddling a box's footprint, a leg's
  // or a lamp's outline lost the light of their lit part (Node::open); 0.08 %
  // and 0.03 % since; 0.05 % and 0.13 % once a coarse element's shadow rays
  // come from its leaves. The table room's hierarchical solve now absorbs
  // more than the gathering, and is the nearer of the two to the path
  // tracer: its default image's mean is 0.9988 of the 1,024-spp reference's,
  // the gathering's 0.9981. The gathering is then no longer the truth there
  // to 0.1 %, and the element links' four visibility rays move the
  // absorbed power by a few tenths of a percent from one seed of their
  // rays to another (the table room: 0.13, 0.14 and 0.20 % over three; a
  // room of 3,001 box polygons 0.6 %): the bound for the table room is
  // 0.25 %.
  std::printf("[ figures  ] |hierarchical / gathering - 1|: Cornell box %.5f, table room %.5f\n", std::abs(cornell - 1),
              std::abs(table - 1));
  EXPECT_LT(std::abs(cornell - 1), 0.001);
  EXPECT_LT(std::abs(table - 1), 0.0025);
  EXPECT_GT(table, 1.0);  // the hierarchical solve loses no more than the gathering
}

TEST(Render, SamplesPerPixelAreHonouredExactly) {
  CameraSpec spec;
  spec.eye = {0, 0, 5};
  spec.look_at = {0, 0, 0};
  spec.up = {0, 1, 0};
  spec.width = 7;
  spec.height = 5;
  const PinholeCamera cam(spec, spec.width, spec.height);
  for (int spp : {1, 3, 5, 16, 17}) {
    std::atomic<long> rays{0};
    render_pixels(cam, spp, 1, "test", [&](const Ray&, Rng&) {
      ++rays;
      return RgbD(1.0);
    });
    EXPECT_EQ(rays.load(), long(spp) * spec.width * spec.height) << spp << " spp";
  }
}

TEST(ImageMetric, WorstBlockIsTheBlockThatDiffers) {
  Image ref(32, 16), img(32, 16);
  for (int y = 0; y < 16; ++y)
    for (int x = 0; x < 32; ++x) ref.at(x, y) = img.at(x, y) = Rgb(x < 8 ? 0.0f : 1.0f);
  for (int y = 8; y < 16; ++y)
    for (int x = 16; x < 24; ++x) img.at(x, y) = Rgb(1.2f);
  for (int y = 0; y < 8; ++y)
    for (int x = 0; x < 8; ++x) img.at(x, y) = Rgb(0.5f);  // dark in the reference: not judged
  const BlockError w = worst_block_error(img, ref, 8);
  EXPECT_NEAR(w.relative, 0.2, 1e-6);
  EXPECT_EQ(w.x, 16);
  EXPECT_EQ(w.y, 8);
}

}  // namespace
}  // namespace penumbra
