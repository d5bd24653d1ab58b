#include "geometry/box_tree.h"

#include <algorithm>

#include "geometry/polygon.h"

namespace penumbra {
namespace {

// Items per leaf: a few boxes tested in a row cost less than another level.
constexpr std::uint32_t kLeafSize = 4;
// The stack of query() holds one pending sibling per level: depth stays
// below it because every split halves the item count (median split).
constexpr int kMaxDepth = 60;

Vec3 centre(const Bounds3& b) { return (b.lo + b.hi) * 0.5; }

}  // namespace

BoxTree::BoxTree(std::span<const Bounds3> boxes) : boxes_(boxes.begin(), boxes.end()) {
  for (std::size_t i = 0; i < boxes_.size(); ++i)
    if (!boxes_[i].empty()) items_.push_back(std::uint32_t(i));
  if (items_.empty()) return;
  nodes_.reserve(2 * items_.size() / kLeafSize + 2);
  nodes_.emplace_back();
  build(0, 0, std::uint32_t(items_.size()), 0);
}

void BoxTree::build(std::uint32_t node, std::uint32_t begin, std::uint32_t end, int depth) {
  Bounds3 box, centres;
  for (std::uint32_t k = begin; k < end; ++k) {
    box.extend(boxes_[items_[k]]);
    centres.extend(centre(boxes_[items_[k]]));
  }
  nodes_[node].box = box;
  if (end - begin <= kLeafSize || depth >= kMaxDepth) {
    nodes_[node].first = begin;
    nodes_[node].count = end - begin;
    return;
  }
  const Vec3 ext = centres.diagonal();
  const int axis = ext.x >= ext.y && ext.x >= ext.z ? 0 : (ext.y >= ext.z ? 1 : 2);
  const std::uint32_t mid = begin + (end - begin) / 2;
  // Ties broken by index: the tree depends on the boxes only.
  std::nth_element(items_.begin() + begin, items_.begin() + mid, items_.begin() + end,
                   [&](std::uint32_t a, std::uint32_t b) {
                     const double ca = centre(boxes_[a])[axis], cb = centre(boxes_[b])[axis];
                     return ca < cb || (ca == cb && a < b);
                   });
  const auto left = std::uint32_t(nodes_.size());
  nodes_.emplace_back();
  nodes_.emplace_back();
  nodes_[node].first = left;
  nodes_[node].count = 0;
  build(left, begin, mid, depth + 1);
  build(left + 1, mid, end, depth + 1);
}

bool segment_meets_box(const Vec3& a, const Vec3& d, const Bounds3& box, double r) {
  double t0 = 0, t1 = 1;
  for (int k = 0; k < 3; ++k) {
    const double lo = box.lo[k] - r, hi = box.hi[k] + r;
    if (d[k] == 0) {
      if (a[k] < lo || a[k] > hi) return false;
      continue;
    }
    double u = (lo - a[k]) / d[k], v = (hi - a[k]) / d[k];
    if (u > v) std::swap(u, v);
    t0 = std::max(t0, u);
    t1 = std::min(t1, v);
    if (t0 > t1) return false;
  }
  return true;
}

namespace {

std::vector<Bounds3> boxes_of(const std::vector<std::array<Vec3, 2>>& segments) {
  std::vector<Bounds3> out(segments.size());
  for (std::size_t i = 0; i < segments.size(); ++i) {
    out[i].extend(segments[i][0]);
    out[i].extend(segments[i][1]);
  }
  return out;
}

}  // namespace

SegmentTree::SegmentTree(std::vector<std::array<Vec3, 2>> segments)
    : segments_(std::move(segments)), tree_(boxes_of(segments_)) {}

bool SegmentTree::holds(const Vec3& a, const Vec3& b, double tol) const {
  Bounds3 box;
  box.extend(a);
  box.extend(b);
  bool found = false;
  tree_.query([&](const Bounds3& bb) { return bb.overlaps(box, tol); },
              [&](int i) {
                const auto& s = segments_[std::size_t(i)];
                found = segment_distance(s[0], s[1], a) <= tol && segment_distance(s[0], s[1], b) <= tol;
                return !found;
              });
  return found;
}

}  // namespace penumbra
