// Pair classification (classify_pair: culled / unoccluded / partial with its
// occluder list) against brute-force visibility sampling on seeded random
// scenes: a few lights and random triangles and quads at random
// orientations, at magnitudes 1e-3, 1 and 1e3. For every (source, receiver)
// pair, random point pairs x on the source and y on the receiver, the
// segment tested against every polygon by tests/support/direct_truth.h
// (double precision, no Embree, no shaft):
//  - culled: no sampled pair has both ends in front of the other's plane;
//  - unoccluded: no such segment is blocked by any polygon;
//  - partial: every polygon blocking such a segment is in the occluder list.
// The spatial queries under them (BoxTree, the point shaft of exact direct
// light, the capsule test of element links) against brute-force scans.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <iostream>
#include <string>
#include <vector>

#include "geometry/box_tree.h"
#include "visibility/shaft.h"
#include "support/direct_truth.h"
#include "support/scene_builder.h"
#include "util/random.h"

namespace penumbra {
namespace {

using test::SceneBuilder;

/// A random triangle or parallelogram centred at c, its edges of length
/// [0.2, 1] * scale, in the plane of a uniformly random normal.
std::vector<Vec3> random_polygon(Rng& rng, const Vec3& c, double scale, bool triangle) {
  const Frame f = Frame::from_normal(c, test::random_unit(rng));
  const double a1 = 2 * kPi * rng.uniform(), a2 = a1 + 0.5 + (kPi - 1.0) * rng.uniform();
  const Vec3 e1 = (f.u * std::cos(a1) + f.v * std::sin(a1)) * (scale * (0.2 + 0.8 * rng.uniform()));
  const Vec3 e2 = (f.u * std::cos(a2) + f.v * std::sin(a2)) * (scale * (0.2 + 0.8 * rng.uniform()));
  if (triangle) return {c - e1 * 0.5 - e2 * 0.5, c + e1 * 0.5 - e2 * 0.5, c + e2 * 0.5};
  return {c - e1 * 0.5 - e2 * 0.5, c + e1 * 0.5 - e2 * 0.5, c + e1 * 0.5 + e2 * 0.5, c - e1 * 0.5 + e2 * 0.5};
}

/// Scene k at magnitude m: 2-3 light quads and 5-9 triangles or quads, all
/// centred in the cube [-m, m]^3.
Scene random_scene(int k, double m) {
  Rng rng(hash_ids(0x9a1c, std::uint64_t(k)));
  SceneBuilder b;
  const int white = b.material("white", {0.5f, 0.5f, 0.5f});
  const int lamp = b.material("lamp", {0, 0, 0}, {5, 5, 5});
  const auto centre = [&] { return Vec3{2 * rng.uniform() - 1, 2 * rng.uniform() - 1, 2 * rng.uniform() - 1} * m; };
  const int lights = 2 + int(rng.next_u32() % 2), others = 5 + int(rng.next_u32() % 5);
  for (int i = 0; i < lights; ++i) b.polygon(random_polygon(rng, centre(), m, false), lamp);
  for (int i = 0; i < others; ++i) b.polygon(random_polygon(rng, centre(), 1.5 * m, rng.uniform() < 0.5), white);
  return b.build();
}

/// A uniform random point of a convex polygon (fan triangles by area).
Vec3 random_point(const ScenePolygon& p, Rng& rng) {
  const auto& v = p.vertices;
  std::vector<double> cdf;
  for (std::size_t k = 1; k + 1 < v.size(); ++k)
    cdf.push_back((cdf.empty() ? 0 : cdf.back()) + length(cross(v[k] - v[0], v[k + 1] - v[0])));
  const double pick = rng.uniform() * cdf.back();
  const std::size_t k = std::size_t(std::lower_bound(cdf.begin(), cdf.end(), pick) - cdf.begin()) + 1;
  const double su = std::sqrt(rng.uniform()), t = rng.uniform();
  return v[0] * (1 - su) + v[k] * (su * (1 - t)) + v[k + 1] * (su * t);
}

struct Tally {
  std::size_t pairs[3] = {0, 0, 0};  // culled, unoccluded, partial
  std::size_t facing = 0, blocked = 0, failures = 0;
};

/// Samples `samples` point pairs of one (source, receiver) pair and checks
/// the class against them. A point pair faces when each end lies farther
/// than `margin` in front of the other's plane: the classifier's own length
/// tolerance decides "behind" within that band.
void check_pair(const Scene& scene, const test::BruteOcclusion& occ, int s, int r, int samples, double margin,
                Tally& tally, const std::string& what) {
  std::vector<int> listed;
  const PairClass cls = classify_pair(scene, s, r, &listed);
  ASSERT_LT(int(cls), 3) << what << ": classify_pair never proves an umbra";
  ++tally.pairs[int(cls)];
  const ScenePolygon &S = scene.polygons[std::size_t(s)], &R = scene.polygons[std::size_t(r)];
  Rng rng(hash_ids(0x5a3b, std::uint64_t(s), std::uint64_t(r)));
  for (int i = 0; i < samples; ++i) {
    const Vec3 x = random_point(S, rng), y = random_point(R, rng);
    if (!(S.plane.signed_distance(y) > margin && R.plane.signed_distance(x) > margin)) continue;
    ++tally.facing;
    // The segment meets the planes of its own two polygons only at its ends:
    // a hit on them is the oracle's rounding at grazing incidence.
    std::vector<int> hit = occ.blockers(x, y);
    std::erase_if(hit, [&](int h) { return h == s || h == r; });
    tally.blocked += !hit.empty();
    std::vector<int> missing;
    for (int h : hit)
      if (cls != PairClass::partial || std::find(listed.begin(), listed.end(), h) == listed.end())
        missing.push_back(h);
    if (cls == PairClass::culled || !missing.empty()) {
      if (++tally.failures <= 5)
        ADD_FAILURE() << what << ": pair (" << s << ", " << r << ") classified " << int(cls)
                      << " (0 culled, 1 unoccluded, 2 partial) but the segment " << x << " - " << y
                      << (cls == PairClass::culled ? " faces both ways"
                                                   : " is blocked by polygon " + std::to_string(missing.front()) +
                                                         ", not in the occluder list")
;
      return;
    }
  }
}

TEST(PairClassification, RandomScenesAgreeWithSampledVisibility) {
  constexpr int kScenes = 24, kSamples = 1000;
  for (const double m : {1e-3, 1.0, 1e3}) {
    Tally t;
    for (int k = 0; k < kScenes; ++k) {
      const Scene scene = random_scene(k, m);
      const test::BruteOcclusion occ(scene);
      const double margin = 4 * SceneTolerances::of(scene).length;
      const std::string what = "scene " + std::to_string(k) + " at magnitude " + std::to_string(m);
      for (int s = 0; s < int(scene.polygons.size()); ++s)
        for (int r = 0; r < int(scene.polygons.size()); ++r)
          if (s != r) check_pair(scene, occ, s, r, kSamples, margin, t, what);
    }
    EXPECT_EQ(t.failures, 0u) << "magnitude " << m;
    // Not vacuous: every class occurs, and many sampled segments are blocked.
    EXPECT_GT(t.pairs[0], 20u) << "magnitude " << m;
    EXPECT_GT(t.pairs[1], 20u) << "magnitude " << m;
    EXPECT_GT(t.pairs[2], 20u) << "magnitude " << m;
    EXPECT_GT(t.blocked, 1000u) << "magnitude " << m;
    std::cout << "[ figures  ] magnitude " << m << ": pairs culled/unoccluded/partial " << t.pairs[0] << "/"
              << t.pairs[1] << "/" << t.pairs[2] << ", facing segments " << t.facing << ", blocked " << t.blocked
              << "\n";
  }
}

TEST(BoxTree, CapsuleQueriesFindExactlyTheBoxesABruteForceScanFinds) {
  Rng rng(0xb0c5);
  std::vector<Bounds3> boxes(500);
  for (Bounds3& b : boxes) {
    const Vec3 c{rng.uniform() * 10, rng.uniform() * 10, rng.uniform() * 10};
    const Vec3 h{rng.uniform() * 0.5, rng.uniform() * 0.5, rng.uniform() * 0.5};
    b.extend(c - h);
    b.extend(c + h);
  }
  boxes[7] = {};  // an empty box is never reported
  const BoxTree tree(boxes);
  EXPECT_EQ(tree.size(), boxes.size() - 1);
  std::size_t found = 0;
  for (int q = 0; q < 200; ++q) {
    const Vec3 a{rng.uniform() * 10, rng.uniform() * 10, rng.uniform() * 10};
    const Vec3 d = Vec3{rng.uniform() - 0.5, rng.uniform() - 0.5, rng.uniform() - 0.5} * 6.0;
    const double r = 0.3 * rng.uniform();
    std::vector<int> got = tree.collect([&](const Bounds3& b) { return segment_meets_box(a, d, b, r); });
    std::sort(got.begin(), got.end());
    std::vector<int> want;
    for (std::size_t i = 0; i < boxes.size(); ++i)
      if (!boxes[i].empty() && segment_meets_box(a, d, boxes[i], r)) want.push_back(int(i));
    ASSERT_EQ(got, want) << "query " << q;
    found += want.size();
  }
  EXPECT_GT(found, 200u);  // not vacuous
}

/// Every polygon that blocks a sampled segment from a point p of the
/// receiver to the light is among the occluders seen from p: exact direct
/// light loses nothing by looking at those alone.
TEST(PairClassification, OccludersSeenFromAPointKeepEveryBlockerOfItsSegmentsToTheLight) {
  std::size_t blocked = 0, culled = 0;
  for (int k = 0; k < 24; ++k) {
    const Scene scene = random_scene(k, 1.0);
    const PairTable pairs(scene);
    const test::BruteOcclusion occ(scene);
    const double margin = 4 * SceneTolerances::of(scene).length;
    Rng rng(hash_ids(0x5ee, std::uint64_t(k)));
    for (int l : scene.lights)
      for (int r = 0; r < int(scene.polygons.size()); ++r) {
        if (r == l || pairs(l, r) != PairClass::partial) continue;
        for (int i = 0; i < 40; ++i) {
          const Vec3 p = random_point(scene.polygons[std::size_t(r)], rng);
          const std::vector<int> seen = pairs.occluders_seen_from(l, r, p);
          culled += pairs.occluders(l, r)->size() - seen.size();
          for (int j = 0; j < 25; ++j) {
            // Only segments along which light travels: each end in front of
            // the other's polygon (beyond the classifier's tolerance band).
            const Vec3 y = random_point(scene.polygons[std::size_t(l)], rng);
            if (!(scene.polygons[std::size_t(l)].plane.signed_distance(p) > margin &&
                  scene.polygons[std::size_t(r)].plane.signed_distance(y) > margin))
              continue;
            std::vector<int> hit = occ.blockers(p, y);
            std::erase_if(hit, [&](int h) { return h == l || h == r; });
            blocked += !hit.empty();
            for (int h : hit)
              ASSERT_TRUE(std::binary_search(seen.begin(), seen.end(), h))
                  << "scene " << k << ", light " << l << ", receiver " << r << ": polygon " << h
                  << " blocks a segment from " << p << " but is not among the occluders seen from it";
          }
        }
      }
  }
  EXPECT_GT(blocked, 500u);  // not vacuous
  EXPECT_GT(culled, 100u);   // and the point shaft drops some of the pair's occluders
  std::cout << "[ figures  ] blocked segments " << blocked << ", pair occluders dropped by point shafts " << culled
            << "\n";
}

/// A pair table that classifies the light rows only (as beyond its size):
/// the capsule test then finds its candidates in the polygon tree, and a
/// segment it calls clear is blocked by no polygon but its two ends'.
TEST(PairClassification, CapsuleTestWithoutAnOccluderListMissesNoBlocker) {
  std::size_t clear = 0, blocked = 0;
  for (int k = 0; k < 24; ++k) {
    const Scene scene = random_scene(k, 1.0);
    const PairTable pairs(scene, 0);
    const test::BruteOcclusion occ(scene);
    Rng rng(hash_ids(0xca95, std::uint64_t(k)));
    const int n = int(scene.polygons.size());
    for (int s = 0; s < n; ++s)
      for (int r = 0; r < n; ++r) {
        if (s == r || std::find(scene.lights.begin(), scene.lights.end(), s) != scene.lights.end()) continue;
        ASSERT_EQ(pairs.occluders(s, r), nullptr);
        for (int i = 0; i < 20; ++i) {
          const Vec3 a = random_point(scene.polygons[std::size_t(r)], rng);
          const Vec3 b = random_point(scene.polygons[std::size_t(s)], rng);
          std::vector<int> hit = occ.blockers(a, b);
          std::erase_if(hit, [&](int h) { return h == s || h == r; });
          blocked += !hit.empty();
          if (pairs.capsule_may_block(s, r, a, b, 0)) continue;
          ++clear;
          ASSERT_TRUE(hit.empty()) << "scene " << k << ": segment " << a << " - " << b << " called clear, blocked by "
                                   << hit.front();
        }
      }
  }
  EXPECT_GT(clear, 500u);  // not vacuous either way
  EXPECT_GT(blocked, 500u);
}

}  // namespace
}  // namespace penumbra
