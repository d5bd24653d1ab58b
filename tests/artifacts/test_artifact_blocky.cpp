// Artifact A, blocky shadows: a shadow sharper than the elements comes out
// as a staircase of element-sized steps on a uniform mesh. Measured as the
// reconstruction error in the penumbra: the lit mesh of `penumbra mesh
// --bounces 0` (direct light only) interpolated at 4000 seeded penumbra
// points of the floor against the exact direct light there, relative to the
// unoccluded light at the same points.
#include <gtest/gtest.h>

#include <sstream>

#include "artifact_util.h"
#include "util/random.h"

namespace penumbra {
namespace {

using namespace artifact;

struct PenumbraPoints {
  std::vector<Vec3> x;
  std::vector<double> exact, open;
};

/// Seeded points of the floor (polygon 0) in the penumbra of the light.
PenumbraPoints penumbra_points(const ExactDirect& truth, int n, Vec2 lo, Vec2 hi) {
  PenumbraPoints s;
  Rng rng(0xb10c);
  for (int tries = 0; tries < 200 * n && int(s.x.size()) < n; ++tries) {
    const Vec3 x{lo.x + (hi.x - lo.x) * rng.uniform(), 0, lo.y + (hi.y - lo.y) * rng.uniform()};
    int cls = 2;
    const double b = truth.radiosity(0, x, &cls);
    if (cls != 1) continue;
    s.x.push_back(x);
    s.exact.push_back(b);
    s.open.push_back(truth.radiosity(0, x, nullptr, false));
  }
  return s;
}

/// Sum |B_reconstructed - B_exact| / sum B_unoccluded over the points.
double penumbra_error(const Mesh& m, const Scene& scene, const PenumbraPoints& s) {
  const Reconstruction rec(m, scene.polygons[0], 0);
  double err = 0, norm = 0;
  std::size_t missing = 0;
  for (std::size_t i = 0; i < s.x.size(); ++i) {
    const auto b = rec.at(s.x[i]);
    if (!b) {
      ++missing;
      continue;
    }
    err += std::abs(*b - s.exact[i]);
    norm += s.open[i];
  }
  EXPECT_EQ(missing, 0u);
  return err / norm;
}

/// Largest |B_vertex - B_exact| over the floor's vertices / the floor's peak.
double vertex_error(const Mesh& m, const ExactDirect& truth, std::size_t* penumbra_vertices) {
  double worst = 0, peak = 0;
  *penumbra_vertices = 0;
  for (std::size_t v = 0; v < m.vertex_count(); ++v) {
    if (m.vertex_polygon[v] != 0) continue;
    int cls = 2;
    const double b = truth.radiosity(0, m.positions[v], &cls);
    *penumbra_vertices += cls == 1;
    peak = std::max(peak, b);
    worst = std::max(worst, std::abs(double(m.radiosity[v].r) - b));
  }
  return worst / peak;
}

/// The floor's penumbra error of the lit mesh of `penumbra mesh --bounces 0
/// --max-edge 0.25 EXTRA` and of a uniform mesh with as many floor vertices.
struct Measured {
  double disc = 0, uniform = 0, uniform_edge = 0;
  std::size_t disc_vertices = 0, uniform_vertices = 0;
};
Measured measure(const std::string& extra) {
  const std::string obj = scene_path("blocky_shadow");
  const Scene scene = load_obj(obj);
  const ExactDirect truth(scene, scene_info("blocky_shadow").bodies);
  static const PenumbraPoints pts = penumbra_points(truth, 4000, {-2, -2}, {2, 2});
  EXPECT_EQ(pts.x.size(), 4000u);
  test::TempDir dir;
  const Mesh disc = penumbra_mesh(obj, "--bounces 0 --max-edge 0.25 " + extra, dir, "disc");
  Measured r;
  r.disc_vertices = vertices_on(disc, 0);
  const Matched uni =
      matched_uniform(obj, "--bounces 0", 0, r.disc_vertices, 0.25 * std::sqrt(700.0 / double(r.disc_vertices)), dir);
  r.uniform_vertices = uni.vertices;
  r.uniform_edge = uni.max_edge;
  r.disc = penumbra_error(disc, scene, pts);
  r.uniform = penumbra_error(uni.mesh, scene, pts);
  std::size_t pen = 0;
  EXPECT_LT(vertex_error(disc, truth, &pen), 1e-5) << "vertex values are the exact direct light";
  std::ostringstream os;
  os << "A blocky shadows (" << (extra.empty() ? "default" : extra) << "): penumbra error / unoccluded light: discontinuity "
     << r.disc << " (" << r.disc_vertices << " floor vertices), uniform " << r.uniform << " (" << r.uniform_vertices
     << " floor vertices, --max-edge " << r.uniform_edge << ")";
  figure(os.str());
  EXPECT_NEAR(double(r.uniform_vertices), double(r.disc_vertices), 0.1 * double(r.disc_vertices));
  return r;
}

TEST(ArtifactBlockyShadows, PenumbraErrorAgainstExactDirectLight) {
  // The occluder at y = 0.32 under a 1 m light at y = 2: the penumbra is
  // ~0.19 m wide, the elements 0.25 m. The discontinuity mesh as made for
  // accuracy (--adaptive 3: error-driven refinement on shadowed receivers)
  // against a uniform mesh with as many floor vertices. Threshold 1 % of the
  // unoccluded light; measured 0.33 % against 2.6 %.
  const Measured m = measure("--adaptive 3");
  constexpr double kThreshold = 0.01;
  EXPECT_LT(m.disc, kThreshold);
  EXPECT_GT(m.uniform, kThreshold) << "the uniform mesh must show the artifact the test is for";
}

TEST(ArtifactBlockyShadows, DefaultMesh) {
  // The default mesh refines the lit receivers in two adaptive passes
  // (measured 0.86 % against 3.97 % for uniform). Without them the penumbra's
  // boundaries are edges but (nearly) no vertex lies inside it, so it
  // interpolates linearly across a penumbra narrower than its elements and
  // is no better than uniform (measured 7.8 % against 7.0 %).
  const Measured m = measure("");
  EXPECT_LT(m.disc, 0.01);
  EXPECT_GT(m.uniform, 0.01) << "the uniform mesh must show the artifact the test is for";
}

}  // namespace
}  // namespace penumbra
