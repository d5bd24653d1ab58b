// Per-receiver arrangement of shadow boundaries (CGAL Arrangement_2 with
// exact predicates and constructions). Meshing-internal; plain types only.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "geometry/vec.h"

namespace penumbra {

/// A 2D segment in a receiver's frame with the order of its discontinuity
/// (0, 1, 2 for D0, D1, D2).
struct LabeledSegment2 {
  Vec2 a, b;
  std::uint8_t kind = 2;
};

struct ReceiverArrangement {
  /// Edges of the arrangement that carry a shadow boundary and are not on the
  /// receiver's boundary: pairwise non-crossing, meeting only at ends. Where
  /// segments of several kinds overlap, the edge has the strongest (lowest) kind.
  std::vector<LabeledSegment2> edges;
  /// Arrangement vertices on the receiver's boundary where a boundary edge
  /// meets a shadow boundary: the neighbours must get them too.
  std::vector<Vec2> boundary_points;
  std::size_t vertices = 0, faces = 0, input_segments = 0, dropped_segments = 0;
};

/// Builds the arrangement of the boundary loop and the traces and reads back
/// its edges in double. Trace ends closer than `tol` to each other or to a
/// corner are welded first, segments shorter than `tol` dropped (the traces
/// are computed in double, so ends meant to coincide differ by rounding), and
/// arrangement edges shorter than `tol` are collapsed after (two nearly
/// coincident lines cross at slivers no mesh should resolve).
ReceiverArrangement build_receiver_arrangement(std::span<const Vec2> boundary,
                                               std::span<const LabeledSegment2> traces, double tol);

}  // namespace penumbra
