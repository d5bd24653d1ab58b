// Artifact C, Mach bands: the eye exaggerates every kink of a shaded
// profile into a bright or dark band, so a reconstruction whose slope
// changes where the true radiosity's does not (element edges crossing a
// penumbra), or that rounds off the kinks the true radiosity has (the D1
// boundaries of a penumbra), shows bands in the wrong places. Measured
// along six scanlines of the floor across the two D1 penumbrae of a
// rectangle (mach_bands), sampled every 5 mm: the second difference of the
// reconstructed radiosity (lit mesh of `penumbra mesh --bounces 0`) and of
// the exact direct light. Its extrema (runs of one sign above 10 % of the
// exact profile's largest, which are its kinks at the penumbra boundaries)
// are compared: a reconstructed extremum above 30 % with no exact one of
// the same sign within 2 cm is spurious, an exact one with no reconstructed
// one there is missing. The piecewise-linear reconstruction of the smooth
// curvature inside a penumbra makes kinks too; on the discontinuity mesh
// they stay below 25 %.
#include <gtest/gtest.h>

#include <iomanip>
#include <sstream>

#include "artifact_util.h"

namespace penumbra {
namespace {

using namespace artifact;

constexpr double kX0 = -1.6, kX1 = 1.0, kStep = 0.005;
const double kLines[] = {-0.37, -0.21, -0.05, 0.11, 0.27, 0.43};  // z of the scanlines
constexpr double kFind = 0.1, kSpurious = 0.3;  // of the exact profile's largest |second difference|
constexpr std::size_t kReach = 4;               // samples: 2 cm

std::vector<double> second_difference(const std::vector<double>& f) {
  std::vector<double> d(f.size(), 0.0);
  for (std::size_t i = 1; i + 1 < f.size(); ++i) d[i] = f[i + 1] - 2 * f[i] + f[i - 1];
  return d;
}

/// The extrema of a second difference: runs of consecutive samples with
/// |d| above tau and one sign (a kink between two samples shows in both),
/// each at its largest |d|: (sample index, sign).
std::vector<std::pair<std::size_t, int>> extrema(const std::vector<double>& d, double tau) {
  std::vector<std::pair<std::size_t, int>> out;
  std::size_t best = 0;
  int run = 0;
  for (std::size_t i = 0; i <= d.size(); ++i) {
    const int s = i < d.size() && std::abs(d[i]) > tau ? (d[i] > 0 ? 1 : -1) : 0;
    if (s != run && run != 0) out.push_back({best, run});
    if (s != 0 && (s != run || std::abs(d[i]) > std::abs(d[best]))) best = i;
    run = s;
  }
  return out;
}

/// Extrema of `a` of |d| above `tau` with no extremum of `b` of the same
/// sign within `reach` samples.
int unmatched(const std::vector<std::pair<std::size_t, int>>& a, const std::vector<double>& da, double tau,
              const std::vector<std::pair<std::size_t, int>>& b, std::size_t reach) {
  int n = 0;
  for (const auto& [i, s] : a) {
    if (std::abs(da[i]) <= tau) continue;
    bool found = false;
    for (const auto& [j, t] : b) found |= s == t && (i > j ? i - j : j - i) <= reach;
    n += !found;
  }
  return n;
}

struct Profiles {
  std::vector<std::vector<double>> exact;  // per scanline
};

const Profiles& exact_profiles(const ExactDirect& truth) {
  static const Profiles p = [&] {
    Profiles out;
    for (double z : kLines) {
      std::vector<double> f;
      for (double x = kX0; x <= kX1 + 1e-12; x += kStep) f.push_back(truth.radiosity(0, Vec3{x, 0, z}));
      out.exact.push_back(std::move(f));
    }
    return out;
  }();
  return p;
}

struct Bands {
  int spurious = 0, missing = 0, exact = 0;
  double strongest = 0;
  int errors() const { return spurious + missing; }
  std::string detail;
};

Bands mach_bands(const Mesh& m, const Scene& scene, const Profiles& p) {
  const Reconstruction rec(m, scene.polygons[0], 0);
  Bands b;
  std::ostringstream os;
  for (std::size_t k = 0; k < p.exact.size(); ++k) {
    std::vector<double> f;
    for (std::size_t i = 0; i < p.exact[k].size(); ++i) {
      const auto v = rec.at(Vec3{kX0 + double(i) * kStep, 0, kLines[k]});
      EXPECT_TRUE(v.has_value());
      f.push_back(v.value_or(0.0));
    }
    const std::vector<double> de = second_difference(p.exact[k]), dr = second_difference(f);
    double peak = 0;
    for (double v : de) peak = std::max(peak, std::abs(v));
    const auto ee = extrema(de, kFind * peak), er = extrema(dr, kFind * peak);
    const int spurious = unmatched(er, dr, kSpurious * peak, ee, kReach);
    const int missing = unmatched(ee, de, 0, er, kReach);
    b.exact += int(ee.size());
    b.spurious += spurious;
    b.missing += missing;
    double strongest = 0;  // the strongest unmatched kink of the reconstruction
    for (const auto& [i, sg] : er) {
      bool found = false;
      for (const auto& [j, t] : ee) found |= sg == t && (i > j ? i - j : j - i) <= kReach;
      if (!found) strongest = std::max(strongest, std::abs(dr[i]) / peak);
    }
    b.strongest = std::max(b.strongest, strongest);
    os << " z " << kLines[k] << ": " << spurious << " + " << missing << " (strongest " << std::setprecision(2)
       << strongest << ");";
  }
  b.detail = os.str();
  return b;
}

struct Result {
  Bands disc, uniform;
};

Result run(const std::string& extra, const Profiles& p) {
  const std::string obj = scene_path("mach_bands");
  const Scene scene = load_obj(obj);
  test::TempDir dir;
  const Mesh disc = penumbra_mesh(obj, "--bounces 0 --max-edge 0.25 " + extra, dir, "disc");
  const std::size_t n = vertices_on(disc, 0);
  const Matched uni = matched_uniform(obj, "--bounces 0", 0, n, 0.25 * std::sqrt(720.0 / double(n)), dir);
  Result r{mach_bands(disc, scene, p), mach_bands(uni.mesh, scene, p)};
  std::ostringstream os;
  os << "C Mach bands (" << (extra.empty() ? "default" : extra) << "): spurious + missing extrema of the second "
     << "difference over " << std::size(kLines) << " scanlines (" << r.disc.exact << " exact): discontinuity "
     << r.disc.spurious << " + " << r.disc.missing << " (" << n << " floor vertices, strongest unmatched kink "
     << r.disc.strongest << "), uniform " << r.uniform.spurious << " + " << r.uniform.missing << " (" << uni.vertices
     << ", strongest " << r.uniform.strongest << ")\n[ figures  ]   discontinuity:" << r.disc.detail
     << "\n[ figures  ]   uniform:      " << r.uniform.detail;
  figure(os.str());
  EXPECT_NEAR(double(uni.vertices), double(n), 0.1 * double(n));
  return r;
}

TEST(ArtifactMachBands, NoSpuriousOrMissingExtremaOfTheSecondDerivative) {
  // At most 2 of the 24 exact extrema wrong. Measured (spurious + missing):
  // default, discontinuity 0 + 0 (strongest unmatched kink 23 %), uniform
  // 16 + 12 (61 %); --adaptive 3, 0 + 0 (21 %) against 13 + 12 (76 %).
  const Scene scene = load_obj(scene_path("mach_bands"));
  const ExactDirect truth(scene, scene_info("mach_bands").bodies);
  const Profiles& p = exact_profiles(truth);
  for (const char* extra : {"", "--adaptive 3"}) {
    const Result r = run(extra, p);
    EXPECT_EQ(r.disc.exact, 24) << "two penumbrae, two kinks each, on six scanlines";
    EXPECT_LE(r.disc.errors(), 2) << extra;
    EXPECT_GT(r.uniform.errors(), 2) << extra << ": the uniform mesh must show the artifact the test is for";
  }
}

}  // namespace
}  // namespace penumbra
