#include "geometry/mesh_locator.h"

#include <algorithm>
#include <cmath>

namespace penumbra {

MeshLocator::MeshLocator(const Mesh& mesh, const Frame& frame, std::span<const int> triangles)
    : frame_(frame) {
  for (int t : triangles) add(mesh, t);
  build_grid();
}

MeshLocator::Hit MeshLocator::locate(const Vec3& p, double tol) const {
  const Vec2 x = frame_.to_local(p);
  Hit best;
  best.outside = HUGE_VAL;
  auto consider = [&](std::size_t k) {
    const double out = outside(tris_[k], x);
    if (out < best.outside) best.outside = out, best.triangle = int(k);
  };
  for (std::size_t k : cell_items(x)) consider(k);
  if (best.outside > tol)  // a rounding gap at a cell's edge: look at all of them
    for (std::size_t k = 0; k < tris_.size(); ++k) consider(k);
  if (best.triangle < 0 || best.outside > tol) return {};
  const Tri& t = tris_[std::size_t(best.triangle)];
  best.l[0] = cross(t.q[1] - x, t.q[2] - x) / t.area2;
  best.l[1] = cross(t.q[2] - x, t.q[0] - x) / t.area2;
  best.l[2] = 1 - best.l[0] - best.l[1];
  best.triangle = t.id;
  return best;
}

void MeshLocator::add(const Mesh& mesh, int t) {
  Tri tr;
  tr.id = t;
  for (int k = 0; k < 3; ++k)
    tr.q[k] = frame_.to_local(mesh.positions[std::size_t(mesh.triangles[std::size_t(t)][std::size_t(k)])]);
  tr.area2 = cross(tr.q[1] - tr.q[0], tr.q[2] - tr.q[0]);
  if (tr.area2 < 0) std::swap(tr.q[1], tr.q[2]), tr.area2 = -tr.area2;
  if (!(tr.area2 > 0)) return;
  for (const Vec2& q : tr.q)
    lo_ = {std::min(lo_.x, q.x), std::min(lo_.y, q.y)}, hi_ = {std::max(hi_.x, q.x), std::max(hi_.y, q.y)};
  tris_.push_back(tr);
}

double MeshLocator::outside(const Tri& t, const Vec2& x) {
  double out = -HUGE_VAL;
  for (int k = 0; k < 3; ++k) {
    const Vec2 a = t.q[k], b = t.q[(k + 1) % 3];
    const double len = std::sqrt(dot(b - a, b - a));
    out = std::max(out, -cross(b - a, x - a) / len);
  }
  return out;
}

void MeshLocator::build_grid() {
  n_ = std::clamp(int(std::ceil(std::sqrt(double(tris_.size()) / 2))), 1, 1024);
  const std::size_t cells = std::size_t(n_) * std::size_t(n_);
  std::vector<std::size_t> count(cells + 1, 0);
  auto for_cells = [&](const Tri& t, auto&& f) {
    Vec2 a = t.q[0], b = t.q[0];
    for (const Vec2& q : t.q)
      a = {std::min(a.x, q.x), std::min(a.y, q.y)}, b = {std::max(b.x, q.x), std::max(b.y, q.y)};
    const auto [i0, j0] = cell_ij(a);
    const auto [i1, j1] = cell_ij(b);
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i) f(std::size_t(j) * std::size_t(n_) + std::size_t(i));
  };
  for (const Tri& t : tris_) for_cells(t, [&](std::size_t c) { ++count[c + 1]; });
  for (std::size_t c = 0; c < cells; ++c) count[c + 1] += count[c];
  start_ = count;
  items_.resize(count[cells]);
  for (std::size_t k = 0; k < tris_.size(); ++k)
    for_cells(tris_[k], [&](std::size_t c) { items_[count[c]++] = k; });
}

std::pair<int, int> MeshLocator::cell_ij(const Vec2& x) const {
  auto axis = [&](double v, double lo, double hi) {
    const double s = hi > lo ? (v - lo) / (hi - lo) : 0;
    return std::clamp(int(std::floor(s * n_)), 0, n_ - 1);
  };
  return {axis(x.x, lo_.x, hi_.x), axis(x.y, lo_.y, hi_.y)};
}

std::span<const std::size_t> MeshLocator::cell_items(const Vec2& x) const {
  if (tris_.empty()) return {};
  const auto [i, j] = cell_ij(x);
  const std::size_t c = std::size_t(j) * std::size_t(n_) + std::size_t(i);
  return {items_.data() + start_[c], start_[c + 1] - start_[c]};
}

}  // namespace penumbra
