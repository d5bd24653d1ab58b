// The exact direct light of artifact_util.h (ExactDirect), which every
// artifact test measures against, checked here against tests/support/direct_truth.h:
// brute-force double-precision occlusion by every scene polygon and a
// stratified Monte Carlo integral over the light. Also the scenes load as
// written (one polygon per OBJ face, in order).
#include <gtest/gtest.h>

#include <iomanip>
#include <sstream>

#include "artifact_util.h"
#include "support/direct_truth.h"
#include "util/random.h"

namespace penumbra {
namespace {

using namespace artifact;

TEST(ArtifactTruth, ExactDirectLightMatchesBruteForceMonteCarlo) {
  // 256 x 256 jittered strata over the light per point, 40 points per
  // receiver: half uniformly over the receiver, half in its penumbra (so
  // the occlusion is checked where it matters). Tolerance: 4 standard
  // errors of the estimate, plus 1e-4 of the unoccluded factor.
  constexpr int kPerSide = 256;
  for (const SceneInfo& info : artifact_scenes()) {
    const Scene scene = load_obj(scene_path(info.name));
    ASSERT_EQ(scene.obj_face_count, int(scene.polygons.size())) << info.name;
    for (std::size_t p = 0; p < scene.polygons.size(); ++p) ASSERT_EQ(scene.polygons[p].obj_face, int(p));
    const ExactDirect truth(scene, info.bodies);
    int checked = 0, penumbra = 0;
    double worst_z = 0;
    for (int l : scene.lights) {
      const std::vector<int> skip{l};
      const test::BruteOcclusion brute(scene, skip);
      for (int r : info.receivers) {
        const ScenePolygon& R = scene.polygons[std::size_t(r)];
        const Frame f = Frame::from_polygon(R.vertices);
        Loop loop;
        for (const Vec3& v : R.vertices) loop.push_back(f.to_local(v));
        Vec2 lo{HUGE_VAL, HUGE_VAL}, hi{-HUGE_VAL, -HUGE_VAL};
        for (const Vec2& q : loop) lo = {std::min(lo.x, q.x), std::min(lo.y, q.y)}, hi = {std::max(hi.x, q.x), std::max(hi.y, q.y)};
        Rng rng(hash_ids(std::uint64_t(r), std::uint64_t(l), 0x7e57));
        int uniform = 0, partial = 0;
        for (int tries = 0; tries < 20000 && (uniform < 20 || partial < 20); ++tries) {
          const Vec2 q{lo.x + (hi.x - lo.x) * rng.uniform(), lo.y + (hi.y - lo.y) * rng.uniform()};
          const Vec3 x = f.to_world(q);
          const Direct d = truth.light(l, x, R.normal);
          const bool take = uniform < 20 || (d.cls == 1 && partial < 20);
          if (!take) continue;
          (uniform < 20 ? uniform : partial) += 1;
          const test::McFactor mc =
              test::mc_light_factor(scene.polygons[std::size_t(l)], brute, x, R.normal, kPerSide, hash_ids(std::uint64_t(tries), 0x3c));
          EXPECT_NEAR(d.unoccluded, mc.unoccluded, 1e-4 * d.unoccluded + 1e-9) << info.name << " at " << x;
          const double tol = 4 * mc.sigma + 1e-4 * d.unoccluded + 1e-9;
          EXPECT_NEAR(d.factor, mc.factor, tol) << info.name << " light " << l << " receiver " << r << " at " << x
                                                << ", class " << d.cls << ", MC blocked " << mc.blocked << "/" << mc.samples;
          if (d.cls == 0) {
            EXPECT_EQ(mc.factor, 0.0) << info.name << " at " << x;
          }
          if (mc.sigma > 0) worst_z = std::max(worst_z, std::abs(d.factor - mc.factor) / mc.sigma);
          ++checked;
          penumbra += d.cls == 1;
        }
      }
    }
    if (!info.bodies.empty()) {
      EXPECT_GE(penumbra, 20) << info.name;
    }
    std::ostringstream os;
    os << info.name << ": " << checked << " points (" << penumbra << " in a penumbra), worst |F - F_mc| / sigma "
       << std::setprecision(3) << worst_z;
    figure(os.str());
  }
}

TEST(ArtifactTruth, ExactDirectLightBesideContactLines) {
  // 1 mm beside the footprint of contact_box (where the projections of the
  // box run far out across the light's plane), at both ends and the middle
  // of each bottom edge, on both sides: against 512 x 512 strata.
  const Scene scene = load_obj(scene_path("contact_box"));
  const ExactDirect truth(scene, scene_info("contact_box").bodies);
  const int light = scene.lights.at(0);
  const std::vector<int> skip{light};
  const test::BruteOcclusion brute(scene, skip);
  const Vec3 up{0, 1, 0};
  int n = 0;
  double worst_z = 0;
  for (int p : scene_info("contact_box").bodies[0]) {
    const auto& v = scene.polygons[std::size_t(p)].vertices;
    for (std::size_t i = 0; i < v.size(); ++i) {
      const Vec3 &a = v[i], &b = v[(i + 1) % v.size()];
      if (a.y != 0 || b.y != 0) continue;
      const Vec3 dir = normalize(b - a), side{dir.z, 0, -dir.x};
      for (double t : {0.0125, 0.5, 0.9875})
        for (double s : {1e-3, -1e-3}) {
          const Vec3 x = a + (b - a) * t + side * s;
          const Direct d = truth.light(light, x, up);
          const test::McFactor mc = test::mc_light_factor(scene.polygons[std::size_t(light)], brute, x, up, 512,
                                                          hash_ids(std::uint64_t(n), 0xc0));
          EXPECT_NEAR(d.factor, mc.factor, 4 * mc.sigma + 1e-4 * d.unoccluded + 1e-9) << "at " << x;
          if (mc.sigma > 0) worst_z = std::max(worst_z, std::abs(d.factor - mc.factor) / mc.sigma);
          ++n;
        }
    }
  }
  EXPECT_EQ(n, 24);
  std::ostringstream os;
  os << "contact_box: " << n << " points 1 mm beside the contact lines, worst |F - F_mc| / sigma " << std::setprecision(3)
     << worst_z;
  figure(os.str());
}

}  // namespace
}  // namespace penumbra
