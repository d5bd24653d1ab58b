// Public interface of discontinuity meshing (Heckbert 1992; Lischinski,
// Tampieri & Greenberg 1992; Drettakis & Fiume 1994). Plain data only.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "geometry/vec.h"

namespace penumbra {

struct Scene;
class Visibility;

/// Order of the discontinuity a traced segment carries: which derivative of the light jumps.
enum class DiscontinuityKind : std::uint8_t {
  d0 = 0,  // value jumps: contact of an occluder with the receiver
  d1 = 1,  // first derivative jumps: light edge parallel to occluder edge
  d2 = 2,  // second derivative jumps: generic vertex-edge event
};

/// What generated a critical surface.
enum class EventType : std::uint8_t {
  ve,       // light vertex x occluder edge
  ev,       // occluder vertex x light edge
  contact,  // occluder edge lying in the receiver's plane
  eee,      // light edge x two occluder edges (a ruled quadric: its trace is a polyline)
};

/// One shadow boundary segment on a receiver polygon, in world coordinates
/// (both ends on the receiver's plane, inside or on its boundary).
struct TracedSegment {
  Vec3 a, b;
  DiscontinuityKind kind = DiscontinuityKind::d2;
  EventType type = EventType::ve;
  int light = -1;     // light polygon
  int receiver = -1;  // receiver polygon
  int occluder = -1;  // the occluder polygon whose edge or vertex made it
};

/// A mesh edge on a shadow boundary, with the order of its discontinuity
/// (0, 1, 2). D0 edges split the mesh: vertices on them get one copy per side.
struct KindedSegment {
  Vec3 a, b;
  std::uint8_t kind = 2;
};

struct EventOptions {
  /// Trim each segment by visibility from the light feature through the
  /// occluder feature (drops the parts that other geometry hides).
  bool trim = true;
  /// Bisection steps when locating where a trimmed segment starts or ends.
  int trim_bisections = 24;
  /// Samples along a segment when looking for hidden parts (twice as many
  /// along a light edge for EEE surfaces).
  int trim_samples = 16;
  /// Trace EEE surfaces (two occluder edges and a light edge). Off by
  /// default: they cost more vertices than they save (the README's figures).
  bool eee = false;
};

/// All extremal VE and EV critical surfaces between `light` and the
/// `occluders`, plus contact edges and (optionally) EEE surfaces, intersected
/// with the plane of `receiver`, clipped to the receiver polygon and
/// (optionally) trimmed by visibility.
std::vector<TracedSegment> trace_events(const Scene& scene, int light, int receiver,
                                        std::span<const int> occluders, const Visibility& vis,
                                        const EventOptions& options = {});

}  // namespace penumbra
