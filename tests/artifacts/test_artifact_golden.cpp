// Golden images: `penumbra render` of small scenes (64 x 64, 16 spp, full
// solve) against references made by the path tracer (`penumbra reference`,
// 8192 spp) stored in tests/golden/ by tools/golden.sh, which also writes
// false-colour difference images. Metrics as `penumbra compare` prints
// them: the mean relative error over 8 x 8 pixel blocks and the ratio of
// the image means. Each scene's tolerances are stated with the noise floor
// of its reference (a second reference with another seed against it, from
// tools/golden.sh) and the measured figures; a deliberately wrong rendering
// (--bounces 0: no interreflection; a uniform mesh four times coarser) must
// fail them.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "artifact_util.h"
#include "io/image.h"

namespace penumbra {
namespace {

using namespace artifact;

struct Golden {
  std::string name, scene, options;
  double block_tol = 0, ratio_tol = 0;  // the test's tolerances
  std::string coarse;                   // a uniform mesh four times coarser
};

/// How gtest prints a scene in the test list and in failures.
void PrintTo(const Golden& g, std::ostream* os) {
  *os << g.name << " (" << g.scene << ", options \"" << g.options << "\")";
}

/// The scenes of tests/golden/scenes.txt with their tolerances here.
std::vector<Golden> golden_scenes() {
  // Noise floor (seed 2 against the stored seed-1 reference, 8192 spp),
  // blocks / pixels: contact_box 0.040 % / 0.36 %, tiled_floor 0.058 % /
  // 0.46 %, cornell_box 0.088 % / 0.56 %; ratios within 0.011 %. Measured
  // (blocks, ratio; over the shooting, gathering and hierarchical solvers):
  //   contact_box: 0.36-0.50 %, 0.997-1.000; --bounces 0 1.55 %, 0.985;
  //     coarse 6.1 %, 0.947.  Tolerance 1 %, ratio within 1 %.
  //   tiled_floor: 0.31-0.59 %, 0.994-0.999; --bounces 0 14.7 %, 0.853;
  //     coarse 4.5 %, 0.958.  Tolerance 1.5 %, ratio within 1.5 %.
  //   cornell_box (--max-edge 80): 2.3-2.7 %, 0.995-1.004; --bounces 0
  //     22.6 %, 0.775; coarse 12.5 %, 0.925. Tolerance 4 % (at 64 x 64 a
  //     block is an eighth of the picture across, so silhouettes weigh more
  //     than at 128 x 128, README), ratio within 1.5 %.
  const std::map<std::string, std::array<double, 2>> tol{
      {"contact_box", {0.01, 0.01}}, {"tiled_floor", {0.015, 0.015}}, {"cornell_box", {0.04, 0.015}}};
  const std::map<std::string, std::string> coarse{
      {"contact_box", "--max-edge 1"}, {"tiled_floor", "--max-edge 1"}, {"cornell_box", "--max-edge 320"}};
  std::vector<Golden> out;
  std::ifstream in(test::source_path("tests/golden/scenes.txt"));
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    Golden g;
    if (!(ls >> g.name) || g.name[0] == '#') continue;
    ls >> g.scene;
    std::getline(ls, g.options);
    const auto t = tol.find(g.name);
    if (t != tol.end()) g.block_tol = t->second[0], g.ratio_tol = t->second[1];
    if (coarse.count(g.name)) g.coarse = coarse.at(g.name);
    out.push_back(g);
  }
  return out;
}

struct Compared {
  double pixels = 0, blocks = 0, ratio = 0;
};

Compared compare(const Image& a, const Image& ref) {
  Compared c;
  c.pixels = mean_relative_error(a, ref);
  c.blocks = mean_relative_error(downsample(a, 8), downsample(ref, 8));
  double sa = 0, sb = 0;
  for (std::size_t i = 0; i < a.pixels.size(); ++i) sa += double(a.pixels[i].sum()), sb += double(ref.pixels[i].sum());
  c.ratio = sa / sb;
  return c;
}

bool passes(const Compared& c, const Golden& g) {
  return c.blocks < g.block_tol && std::abs(c.ratio - 1) < g.ratio_tol;
}

/// `penumbra render SCENE -o IMG --width 64 --height 64 --spp 16 OPTIONS`.
std::optional<Image> render(const Golden& g, const std::string& options, const test::TempDir& dir,
                            const std::string& tag) {
  const std::string exr = dir.file(tag + ".exr");
  const test::RunResult r = test::run_penumbra("render '" + test::source_path(g.scene) + "' -o '" + exr +
                                                   "' --width 64 --height 64 --spp 16 --threads 1 --quiet " + options,
                                               dir);
  if (r.exit_code != 0) {
    ADD_FAILURE() << g.name << ": penumbra render " << options << " exited " << r.exit_code << ": " << r.err;
    return std::nullopt;
  }
  return read_exr(exr);
}

std::string describe(const char* what, const Compared& c) {
  std::ostringstream os;
  os << what << " pixels " << c.pixels << ", blocks " << c.blocks << ", ratio " << c.ratio;
  return os.str();
}

class ArtifactGolden : public ::testing::TestWithParam<Golden> {};

TEST_P(ArtifactGolden, RenderMatchesThePathTracedReference) {
  const Golden& g = GetParam();
  ASSERT_GT(g.block_tol, 0) << g.name << ": no tolerance stated for this scene";
  const auto t0 = std::chrono::steady_clock::now();
  const Image ref = read_exr(test::source_path("tests/golden/" + g.name + ".exr"));
  ASSERT_EQ(ref.width, 64);
  ASSERT_EQ(ref.height, 64);
  test::TempDir dir;
  const auto img = render(g, g.options, dir, "render");
  ASSERT_TRUE(img.has_value());
  const Compared c = compare(*img, ref);
  EXPECT_LT(c.blocks, g.block_tol) << g.name;
  EXPECT_NEAR(c.ratio, 1.0, g.ratio_tol) << g.name;
  // Deliberately wrong renderings fail the same tolerances.
  const auto direct = render(g, g.options + " --bounces 0", dir, "bounces0");
  const auto coarse = render(g, "--mesh uniform " + g.coarse, dir, "coarse");  // instead of the scene's options
  ASSERT_TRUE(direct && coarse);
  const Compared cd = compare(*direct, ref), cc = compare(*coarse, ref);
  EXPECT_FALSE(passes(cd, g)) << g.name << ": --bounces 0 must fail: " << describe("", cd);
  EXPECT_FALSE(passes(cc, g)) << g.name << ": a coarse uniform mesh must fail: " << describe("", cc);
  std::ostringstream os;
  os << "golden " << g.name << " (tolerance blocks " << g.block_tol << ", ratio within " << g.ratio_tol << "): "
     << describe("render", c) << "; " << describe("--bounces 0", cd) << "; " << describe("coarse uniform", cc) << "; "
     << seconds_since(t0) << " s";
  figure(os.str());
}

TEST(ArtifactGoldenCompare, DiffWritesAFalseColourRelativeDifference) {
  // relative_difference_image: black where equal, red ramp brighter, blue
  // darker, yellow / cyan past full scale; background (both black) black.
  Image ref(4, 1), a(4, 1);
  for (int x = 0; x < 3; ++x) ref.at(x, 0) = Rgb(1.0f);
  a.at(0, 0) = Rgb(1.0f);
  a.at(1, 0) = Rgb(1.05f);
  a.at(2, 0) = Rgb(0.5f);
  const Image d = relative_difference_image(a, ref, 0.1);
  EXPECT_EQ(d.at(0, 0), Rgb(0.0f));
  EXPECT_NEAR(double(d.at(1, 0).r), 0.5, 1e-5);
  EXPECT_EQ(d.at(1, 0).g, 0.0f);
  EXPECT_EQ(d.at(2, 0), Rgb(0, 1, 1)) << "50 % darker is past the 10 % full scale: cyan";
  EXPECT_EQ(d.at(3, 0), Rgb(0.0f));
  // Through the CLI: `penumbra compare A B --diff D.png`.
  test::TempDir dir;
  const std::string ref_exr = test::source_path("tests/golden/contact_box.exr"), png = dir.file("diff.png");
  const test::RunResult r = test::run_penumbra("compare '" + ref_exr + "' '" + ref_exr + "' --diff '" + png + "'", dir);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("mean_relative_error_8x8_blocks 0.000000"), std::string::npos) << r.out;
  EXPECT_TRUE(std::filesystem::exists(png));
}

INSTANTIATE_TEST_SUITE_P(Artifact, ArtifactGolden, ::testing::ValuesIn(golden_scenes()),
                         [](const ::testing::TestParamInfo<Golden>& p) { return p.param.name; });

}  // namespace
}  // namespace penumbra
