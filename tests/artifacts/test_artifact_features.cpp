// Artifact B, missing features: lighting detail smaller than the elements
// falls between the vertices and vanishes (or is smeared into a blob). Two
// features, each integrated over regions of its receiver from the lit mesh
// of `penumbra mesh --bounces 0` (exactly: the interpolated radiosity
// integrated triangle piece by triangle piece) against the exact integral:
//  - the shadows of a thin pole and a thin wire on the floor
//    (thin_features): the error of the integral over each region, relative
//    to the light the shadow takes away there;
//  - the bright patch a small light makes on a wall 5 cm away (wall_spot):
//    relative to the patch's own integral.
#include <gtest/gtest.h>

#include <iomanip>
#include <sstream>

#include "artifact_util.h"

namespace penumbra {
namespace {

using namespace artifact;

/// A parallelogram of the receiver (world corners o, o + a, o + a + b, o + b).
struct Region {
  const char* name;
  Vec3 o, a, b;
};

struct RegionFigures {
  double exact = 0, open = 0, rec = 0;
};

/// The exact integrals over a region (midpoint rule on na x nb cells: the
/// exact radiosity is continuous here, with kinks along the shadow lines).
RegionFigures exact_integrals(const Region& g, const ExactDirect& truth, int receiver, int na, int nb) {
  RegionFigures f;
  const double w = length(cross(g.a, g.b)) / (double(na) * double(nb));
  for (int j = 0; j < nb; ++j)
    for (int i = 0; i < na; ++i) {
      const auto [b, open] = truth.radiosity_pair(receiver, g.o + g.a * ((i + 0.5) / na) + g.b * ((j + 0.5) / nb));
      f.exact += w * b;
      f.open += w * open;
    }
  return f;
}

/// The exact integral of the reconstruction over the region.
double reconstructed_integral(const Region& g, const Reconstruction& rec) {
  Loop loop{rec.local(g.o), rec.local(g.o + g.a), rec.local(g.o + g.a + g.b), rec.local(g.o + g.b)};
  if (loop_area(loop) < 0) std::reverse(loop.begin(), loop.end());
  return rec.integral(loop);
}

/// Shadow regions of thin_features: the pole's shadow (from its base at
/// (0.9, 0, 0.35) away from the light, ~0.9 m long) in three pieces, the
/// wire's (along x at z ~ -1.25) in four.
std::vector<Region> shadow_regions() {
  std::vector<Region> r;
  const Vec3 base{0.9, 0, 0.35};
  const Vec3 along = normalize(Vec3{0.9, 0, 0.35}), across{-along.z, 0, along.x};
  const char* pole_names[] = {"pole 0-0.3 m", "pole 0.3-0.6 m", "pole 0.6-0.9 m"};
  for (int k = 0; k < 3; ++k) {
    const double w = 0.12 + 0.12 * k;  // the penumbra widens away from the base
    r.push_back({pole_names[k], base + along * (0.02 + 0.3 * k) - across * w, along * 0.3, across * (2 * w)});
  }
  const char* wire_names[] = {"wire x -1..-0.5", "wire x -0.5..0", "wire x 0..0.5", "wire x 0.5..1"};
  for (int k = 0; k < 4; ++k) r.push_back({wire_names[k], Vec3{-1 + 0.5 * k, 0, -1.5}, Vec3{0.5, 0, 0}, Vec3{0, 0, 0.5}});
  return r;
}

struct FeatureError {
  double worst = 0, mean = 0;
  std::string detail;
};

/// Per region |integral(reconstruction) - integral(exact)| / integral(open - exact).
FeatureError shadow_error(const Mesh& m, const Scene& scene, const std::vector<Region>& regions,
                          const std::vector<RegionFigures>& exact) {
  const Reconstruction rec(m, scene.polygons[0], 0);
  FeatureError e;
  std::ostringstream os;
  os << std::setprecision(3);
  for (std::size_t k = 0; k < regions.size(); ++k) {
    const double deficit = exact[k].open - exact[k].exact;
    const double rel = std::abs(reconstructed_integral(regions[k], rec) - exact[k].exact) / deficit;
    e.worst = std::max(e.worst, rel);
    e.mean += rel / double(regions.size());
    os << " " << regions[k].name << " " << rel << ";";
  }
  e.detail = os.str();
  return e;
}

struct ShadowRun {
  FeatureError disc, uniform;
  std::size_t disc_vertices = 0, uniform_vertices = 0;
};

ShadowRun shadow_run(const std::string& extra, const std::vector<Region>& regions,
                     const std::vector<RegionFigures>& exact) {
  const std::string obj = scene_path("thin_features");
  const Scene scene = load_obj(obj);
  test::TempDir dir;
  ShadowRun r;
  const Mesh disc = penumbra_mesh(obj, "--bounces 0 --max-edge 0.25 " + extra, dir, "disc");
  r.disc_vertices = vertices_on(disc, 0);
  const Matched uni =
      matched_uniform(obj, "--bounces 0", 0, r.disc_vertices, 0.25 * std::sqrt(950.0 / double(r.disc_vertices)), dir);
  r.uniform_vertices = uni.vertices;
  r.disc = shadow_error(disc, scene, regions, exact);
  r.uniform = shadow_error(uni.mesh, scene, regions, exact);
  std::ostringstream os;
  os << "B thin shadows (" << (extra.empty() ? "default" : extra)
     << "): region integral error / the light the shadow takes away: discontinuity worst " << r.disc.worst
     << ", mean " << r.disc.mean << " (" << r.disc_vertices << " floor vertices); uniform worst " << r.uniform.worst
     << ", mean " << r.uniform.mean << " (" << r.uniform_vertices << " floor vertices, --max-edge " << uni.max_edge
     << ")\n[ figures  ]   discontinuity:" << r.disc.detail << "\n[ figures  ]   uniform:      " << r.uniform.detail;
  figure(os.str());
  EXPECT_NEAR(double(r.uniform_vertices), double(r.disc_vertices), 0.1 * double(r.disc_vertices));
  return r;
}

TEST(ArtifactMissingFeatures, ThinOccluderShadowsHaveTheirExactIntegral) {
  // Pole 4 cm thick, wire 3 cm, light 0.4 m: shadows 4-30 cm wide against
  // 0.25 m elements. Seven regions along the two shadows (0.3 x 0.24-0.72 m
  // and 0.5 x 0.5 m); each takes away 5-10 mW of the floor's direct light.
  // Default mesh (two adaptive passes): every region below 2 % (measured
  // 0.72 % against 9.0 % for uniform; before adaptive refinement became the
  // default, 20.6 % against 52.6 %). With --adaptive 3: every region below
  // 2 % (measured 0.19 % against 5.4 %).
  const auto t0 = std::chrono::steady_clock::now();
  const Scene scene = load_obj(scene_path("thin_features"));
  const ExactDirect truth(scene, scene_info("thin_features").bodies);
  const std::vector<Region> regions = shadow_regions();
  std::vector<RegionFigures> exact;
  for (const Region& g : regions) exact.push_back(exact_integrals(g, truth, 0, 40, 100));

  const ShadowRun plain = shadow_run("", regions, exact);
  EXPECT_LT(plain.disc.worst, 0.02);
  EXPECT_GT(plain.uniform.worst, 0.02) << "the uniform mesh must show the artifact the test is for";
  const ShadowRun refined = shadow_run("--adaptive 3", regions, exact);
  EXPECT_LT(refined.disc.worst, 0.02);
  EXPECT_GT(refined.uniform.worst, 0.02) << "the uniform mesh must show the artifact the test is for";
  figure("B thin shadows: " + std::to_string(seconds_since(t0)) + " s");
}

TEST(ArtifactMissingFeatures, SmallLightNearAWallMakesItsExactPatch) {
  // A 0.1 m light 5 cm from a wall, 0.25 m elements: the patch's integral
  // over a 0.2 m and a 0.6 m square centred on the light's foot, within 5 %.
  // The pair (light, wall) is unoccluded, so nothing is traced: only the
  // adaptive refinement of lit receivers resolves the patch (measured -62.8 %
  // and -32.3 % for both meshes when it refined shadowed receivers only).
  const auto t0 = std::chrono::steady_clock::now();
  const std::string obj = scene_path("wall_spot");
  const Scene scene = load_obj(obj);
  const ExactDirect truth(scene, {});
  test::TempDir dir;
  const std::vector<Region> regions{{"0.2 m square", {0.13, 0.97, 0}, {0.2, 0, 0}, {0, 0.2, 0}},
                                    {"0.6 m square", {-0.07, 0.77, 0}, {0.6, 0, 0}, {0, 0.6, 0}}};
  std::vector<RegionFigures> exact;
  for (const Region& g : regions) exact.push_back(exact_integrals(g, truth, 0, 120, 120));
  auto worst_error = [&](const Mesh& m, std::string& detail) {
    const Reconstruction rec(m, scene.polygons[0], 0);
    double worst = 0;
    std::ostringstream os;
    os << std::setprecision(3);
    for (std::size_t k = 0; k < regions.size(); ++k) {
      const double rel = (reconstructed_integral(regions[k], rec) - exact[k].exact) / exact[k].exact;
      worst = std::max(worst, std::abs(rel));
      os << " " << regions[k].name << " " << rel << ";";
    }
    detail = os.str();
    return worst;
  };
  const Mesh disc = penumbra_mesh(obj, "--bounces 0 --max-edge 0.25 --adaptive 3", dir, "disc");
  const std::size_t n = vertices_on(disc, 0);
  const Matched uni = matched_uniform(obj, "--bounces 0", 0, n, 0.25, dir);
  std::string dd, du;
  const double ed = worst_error(disc, dd), eu = worst_error(uni.mesh, du);
  std::ostringstream os;
  os << "B wall patch: relative error of the patch's integral: discontinuity (--adaptive 3, " << n << " vertices)" << dd
     << " uniform (" << uni.vertices << " vertices)" << du << " " << seconds_since(t0) << " s";
  figure(os.str());
  constexpr double kThreshold = 0.05;
  EXPECT_GT(eu, kThreshold) << "the uniform mesh must show the artifact the test is for";
  EXPECT_NEAR(double(uni.vertices), double(n), 0.1 * double(n));
  EXPECT_LT(ed, kThreshold);
}

}  // namespace
}  // namespace penumbra
