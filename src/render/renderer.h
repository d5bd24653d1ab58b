// Display of a lit mesh: Embree primary rays, stratified supersampling,
// linear interpolation of vertex radiosity. Output is radiance L = B / pi.
#pragma once

#include <span>

#include <cstdint>
#include <functional>

#include "io/image.h"
#include "render/camera.h"
#include "util/random.h"

namespace penumbra {

struct Mesh;

struct RenderOptions {
  int spp = 16;  // samples per pixel, each in its own cell of a square grid
  std::uint64_t seed = 1;
};

Image render_mesh(const Mesh& mesh, const Visibility& mesh_bvh, const PinholeCamera& camera,
                  const RenderOptions& options);

/// A segment to draw over an image (render --wireframe), in linear colour.
struct WireEdge {
  Vec3 a, b;
  Rgb colour;
};

/// Draws the visible parts of `edges` over `image` (rendered from `cam`),
/// one pixel wide: a pixel along an edge is drawn when the primary ray
/// through its centre first meets the mesh within a small distance of the
/// edge, so edges behind a surface stay hidden.
void draw_wireframe(Image& image, const Visibility& mesh_bvh, const PinholeCamera& cam, std::span<const WireEdge> edges);

/// Jittered stratified sample k of n (n a square) in the unit square.
void stratified_sample(int k, int side, double jx, double jy, double& u, double& v);

/// The pixel loop shared by the display and the path tracer: rows in
/// parallel, exactly `spp` stratified camera rays per pixel (in distinct
/// cells of the smallest square grid that holds them),
/// each pixel's random numbers seeded from (seed, pixel index) so the image
/// is the same at any thread count; the box-filtered mean of `radiance`.
/// Throws RunError naming the pixel if it is not finite.
using RadianceFn = std::function<RgbD(const Ray& ray, Rng& rng)>;
Image render_pixels(const PinholeCamera& camera, int spp, std::uint64_t seed, const char* stage,
                    const RadianceFn& radiance);

}  // namespace penumbra
