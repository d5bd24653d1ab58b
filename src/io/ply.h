// The lit mesh as binary little-endian PLY; the schema is in README.md, section 'File formats'.
#pragma once

#include <span>
#include <string>

#include "geometry/mesh.h"

namespace penumbra {

struct PlyWriteOptions {
  /// Multiplier applied to radiance (B / pi) before the sRGB tone map of the
  /// uchar red/green/blue viewer colours.
  double exposure = 1.0;
};

/// Writes the mesh atomically. `polygon_obj_face[p]` is the OBJ face index of
/// scene polygon p (written as the face property `polygon`); when empty the
/// mesh's triangle_polygon values are written as they are. Coordinates are
/// float unless float cannot hold them to 1e-6 of the mesh's size, then double.
/// Throws RunError on I/O failure, and if any value is NaN or Inf.
void write_ply(const std::string& path, const Mesh& mesh, std::span<const int> polygon_obj_face = {},
               const PlyWriteOptions& options = {});

/// What both lit-mesh writers refuse before a byte is written: sizes that
/// disagree, indices out of range, a polygon with no OBJ face, NaN or Inf.
/// Throws RunError naming `path`.
void check_lit_mesh(const std::string& path, const Mesh& mesh, std::span<const int> polygon_obj_face);

/// Reads a PLY written by write_ply (or any triangle PLY with the same
/// properties; ASCII or binary). triangle_polygon gets the file's `polygon`
/// values (0 when absent), vertex_polygon is derived from the faces,
/// radiosity from radiosity_r/g/b (or from red/green/blue when absent, as
/// sRGB radiance × pi). Throws InputError naming the file on bad input.
Mesh read_ply(const std::string& path);

}  // namespace penumbra
