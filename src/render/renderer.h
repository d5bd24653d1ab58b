// Display of a lit mesh: Embree primary rays, stratified supersampling,
// linear interpolation of vertex radiosity. Output is radiance L = B / pi.
#pragma once

#include "io/image.h"
#include "render/camera.h"

namespace penumbra {

struct Mesh;

struct RenderOptions {
  int spp = 4;  // stratified samples per pixel (rounded up to a square)
  std::uint64_t seed = 1;
};

Image render_mesh(const Mesh& mesh, const Visibility& mesh_bvh, const PinholeCamera& camera,
                  const RenderOptions& options);

/// Jittered stratified sample k of n (n a square) in the unit square.
void stratified_sample(int k, int side, double jx, double jy, double& u, double& v);

}  // namespace penumbra
