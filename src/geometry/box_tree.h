// A static bounding volume hierarchy over axis-aligned boxes (Kay & Kajiya
// 1986, "Ray tracing complex scenes"; built top-down by median splits on the
// longest axis of the boxes' centres, as in Goldsmith & Salmon 1987's
// discussion of hierarchy quality). It answers "which boxes may meet this
// region" for any region that can say whether it may meet a box: shafts,
// capsules, pyramids. The region test must be conservative (false only when
// the region cannot meet the box); then no item is missed.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "geometry/vec.h"

namespace penumbra {

class BoxTree {
 public:
  BoxTree() = default;
  /// Item i has box boxes[i]. Empty boxes are never reported.
  explicit BoxTree(std::span<const Bounds3> boxes);

  /// Calls visit(i) for every item whose box `may_meet` accepts and whose
  /// ancestors' boxes it accepted too, in a fixed order (the tree's, which
  /// depends on the boxes only). visit returns false to stop early.
  template <class MayMeet, class Visit>
  void query(MayMeet&& may_meet, Visit&& visit) const {
    if (nodes_.empty()) return;
    std::uint32_t stack[64];
    int top = 0;
    stack[top++] = 0;
    while (top > 0) {
      const Node& n = nodes_[stack[--top]];
      if (!may_meet(n.box)) continue;
      if (n.count > 0) {
        for (std::uint32_t k = n.first; k < n.first + n.count; ++k)
          if (may_meet(boxes_[items_[k]]) && !visit(int(items_[k]))) return;
        continue;
      }
      stack[top++] = n.first + 1;  // right child
      stack[top++] = n.first;      // left child, visited first
    }
  }

  /// The items query() would visit, in its order.
  template <class MayMeet>
  std::vector<int> collect(MayMeet&& may_meet) const {
    std::vector<int> out;
    query(may_meet, [&](int i) { out.push_back(i); return true; });
    return out;
  }

  std::size_t size() const { return items_.size(); }

 private:
  struct Node {
    Bounds3 box;
    std::uint32_t first = 0;  // leaf: first item; inner: left child (right is first + 1)
    std::uint32_t count = 0;  // items in a leaf; 0 for an inner node
  };
  void build(std::uint32_t node, std::uint32_t begin, std::uint32_t end, int depth);

  std::vector<Bounds3> boxes_;
  std::vector<std::uint32_t> items_;
  std::vector<Node> nodes_;
};

/// Segments in a box tree, asked which of them pass near given points: the
/// traced shadow boundaries of a polygon, for the passes that must leave
/// the mesh's edges and vertices on them alone (a floor holds thousands).
class SegmentTree {
 public:
  explicit SegmentTree(std::vector<std::array<Vec3, 2>> segments);
  /// Whether one segment passes within `tol` of both a and b (a == b: of a).
  bool holds(const Vec3& a, const Vec3& b, double tol) const;

 private:
  std::vector<std::array<Vec3, 2>> segments_;
  BoxTree tree_;
};

/// Does the segment a + t d, t in [0, 1], meet the box grown by r on every
/// side (slab test)? A conservative test for the capsule of radius r around
/// the segment.
bool segment_meets_box(const Vec3& a, const Vec3& d, const Bounds3& box, double r);

}  // namespace penumbra
