#include "render/renderer.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <tbb/parallel_for.h>

#include "geometry/mesh.h"
#include "scene/scene.h"
#include "util/error.h"
#include "util/log.h"

namespace penumbra {

void stratified_sample(int k, int side, double jx, double jy, double& u, double& v) {
  u = (double(k % side) + jx) / side;
  v = (double(k / side) + jy) / side;
}

namespace {

/// Radiance at a hit: barycentric interpolation of vertex radiosity, / pi.
/// Surfaces are seen from their front only; the back of a polygon is black.
RgbD shade(const Mesh& mesh, const Hit& h, const Vec3& dir) {
  if (!h.hit || dot(h.geometric_normal, dir) >= 0) return {};
  const auto& f = mesh.triangles[std::size_t(h.triangle)];
  const double w0 = 1 - h.u - h.v;
  const RgbD b = to_double(mesh.radiosity[std::size_t(f[0])]) * w0 +
                 to_double(mesh.radiosity[std::size_t(f[1])]) * h.u +
                 to_double(mesh.radiosity[std::size_t(f[2])]) * h.v;
  return b / kPi;
}

/// The cells of a side x side grid that a pixel's `n` samples take: all of
/// them when n fills the grid, else n distinct cells drawn uniformly (a
/// partial Fisher-Yates shuffle), so each sample is still stratified and
/// the mean of exactly n samples stays an unbiased box filter.
std::vector<int> sample_cells(int n, int side, Rng& rng) {
  std::vector<int> cells(std::size_t(side) * std::size_t(side));
  for (std::size_t i = 0; i < cells.size(); ++i) cells[i] = int(i);
  if (std::size_t(n) == cells.size()) return cells;
  for (std::size_t i = 0; i < std::size_t(n); ++i) {
    const std::size_t j = i + std::size_t(rng.uniform() * double(cells.size() - i));
    std::swap(cells[i], cells[std::min(j, cells.size() - 1)]);
  }
  cells.resize(std::size_t(n));
  return cells;
}

}  // namespace

Image render_pixels(const PinholeCamera& cam, int spp, std::uint64_t seed, const char* stage,
                    const RadianceFn& radiance) {
  Image img(cam.width(), cam.height());
  const int n = std::max(1, spp);
  const int side = int(std::ceil(std::sqrt(double(n))));
  Progress progress(stage, std::uint64_t(cam.height()));
  tbb::parallel_for(0, cam.height(), [&](int y) {
    for (int x = 0; x < cam.width(); ++x) {
      Rng rng(hash_ids(seed, std::uint64_t(y) * std::uint64_t(cam.width()) + std::uint64_t(x)));
      RgbD sum;
      for (int k : sample_cells(n, side, rng)) {
        double u, v;
        stratified_sample(k, side, rng.uniform(), rng.uniform(), u, v);
        sum += radiance(cam.ray(x + u, y + v), rng);
      }
      const RgbD mean = sum / double(n);
      if (!mean.finite()) throw RunError(fmt::format("{}: non-finite pixel ({}, {})", stage, x, y));
      img.at(x, y) = to_float(mean);
    }
    progress.advance();
  });
  progress.done();
  return img;
}

Image render_mesh(const Mesh& mesh, const Visibility& bvh, const PinholeCamera& cam,
                  const RenderOptions& opt) {
  return render_pixels(cam, opt.spp, opt.seed, "render", [&](const Ray& r, Rng&) {
    return shade(mesh, bvh.intersect(r), r.direction);
  });
}

namespace {

/// Draws the pixel at (x, y) when the edge point q is what its primary ray
/// sees first: the hit lies within `tol` of q along the ray.
void plot(Image& image, const Visibility& bvh, const PinholeCamera& cam, double x, double y, const Vec3& q, double tol,
          const Rgb& colour) {
  const int px = int(std::floor(x)), py = int(std::floor(y));
  if (px < 0 || py < 0 || px >= image.width || py >= image.height) return;
  const Ray r = cam.ray(px + 0.5, py + 0.5);
  const Hit h = bvh.intersect(r);
  const double depth = length(q - r.origin);
  if (h.hit && h.t < depth - tol) return;  // something nearer hides the edge
  image.at(px, py) = colour;
}

}  // namespace

void draw_wireframe(Image& image, const Visibility& bvh, const PinholeCamera& cam, std::span<const WireEdge> edges) {
  for (const WireEdge& e : edges) {
    double xa, ya, xb, yb;
    if (!cam.project(e.a, xa, ya) || !cam.project(e.b, xb, yb)) continue;
    // One step per pixel along the longer image axis; the edge's own length
    // (a few per mille) is how far the surface it lies on may be from it.
    const int steps = int(std::ceil(std::min(4.0 * (image.width + image.height), std::max(std::abs(xb - xa), std::abs(yb - ya))))) + 1;
    const double tol = 0.02 * length(e.b - e.a) + 1e-3 * length(e.a - cam.ray(0, 0).origin);
    for (int k = 0; k <= steps; ++k) {
      const double t = double(k) / double(steps);
      plot(image, bvh, cam, xa + (xb - xa) * t, ya + (yb - ya) * t, e.a + (e.b - e.a) * t, tol, e.colour);
    }
  }
}

}  // namespace penumbra
