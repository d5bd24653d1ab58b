#include "geometry/mesh_locator.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace penumbra {

namespace {

/// A cell holding more triangles than this gets a finer grid of its own.
constexpr std::size_t kCellLimit = 12;
/// Levels of grids at most below the top one, and cells a side at most
/// for the top grid and the finer ones.
constexpr int kFinerLevels = 3;
constexpr int kTopCells = 1024, kFinerCells = 32;

/// The cells a side for about two of `count` triangles a cell.
int cells_for(std::size_t count, int most) {
  return std::clamp(int(std::ceil(std::sqrt(double(count) / 2))), 1, most);
}

}  // namespace

MeshLocator::MeshLocator(const Mesh& mesh, const Frame& frame, std::span<const int> triangles)
    : frame_(frame) {
  for (int t : triangles) add(mesh, t);
  if (tris_.empty()) return;
  Vec2 lo{HUGE_VAL, HUGE_VAL}, hi{-HUGE_VAL, -HUGE_VAL};
  for (const Tri& t : tris_)
    for (const Vec2& q : t.q) lo = {std::min(lo.x, q.x), std::min(lo.y, q.y)}, hi = {std::max(hi.x, q.x), std::max(hi.y, q.y)};
  std::vector<std::uint32_t> all(tris_.size());
  std::iota(all.begin(), all.end(), 0u);
  grids_.push_back(make_grid(lo, hi, all, cells_for(all.size(), kTopCells)));
  refine(0, 0);
}

MeshLocator::Hit MeshLocator::locate(const Vec3& p, double tol) const {
  const Vec2 x = frame_.to_local(p);
  Hit best;
  best.outside = HUGE_VAL;
  auto consider = [&](std::size_t k) {
    const double out = outside(tris_[k], x);
    if (out < best.outside) best.outside = out, best.triangle = int(k);
  };
  const std::span<const std::uint32_t> finest = finest_items(x);
  for (std::size_t k : finest) consider(k);
  if (best.outside > tol && !grids_.empty()) {  // nothing near in the finest cell: the top cell's
    const std::span<const std::uint32_t> top = grids_[0].cell_items(grids_[0].cell(x));
    if (top.data() != finest.data())
      for (std::size_t k : top) consider(k);
  }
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
  for (int k = 0; k < 3; ++k) {
    const Vec2 d = tr.q[(k + 1) % 3] - tr.q[k];
    tr.e[k] = d * (1 / std::sqrt(dot(d, d)));
  }
  tris_.push_back(tr);
}

/// The largest signed distance of x beyond the triangle's edge lines.
double MeshLocator::outside(const Tri& t, const Vec2& x) {
  double out = -HUGE_VAL;
  for (int k = 0; k < 3; ++k) out = std::max(out, -cross(t.e[k], x - t.q[k]));
  return out;
}

/// An n x n grid over [lo, hi] holding `items`, each in every cell its
/// bounding box meets (clamped to the grid).
MeshLocator::Grid MeshLocator::make_grid(const Vec2& lo, const Vec2& hi, std::span<const std::uint32_t> items,
                                         int n) const {
  Grid g{lo, hi, n, {}, {}, {}};
  const std::size_t cells = std::size_t(n) * std::size_t(n);
  std::vector<std::uint32_t> count(cells + 1, 0);
  auto for_cells = [&](const Tri& t, auto&& f) {
    Vec2 a = t.q[0], b = t.q[0];
    for (const Vec2& q : t.q) a = {std::min(a.x, q.x), std::min(a.y, q.y)}, b = {std::max(b.x, q.x), std::max(b.y, q.y)};
    const auto [i0, j0] = g.cell_ij(a);
    const auto [i1, j1] = g.cell_ij(b);
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i) f(std::size_t(j) * std::size_t(n) + std::size_t(i));
  };
  for (std::uint32_t k : items) for_cells(tris_[k], [&](std::size_t c) { ++count[c + 1]; });
  for (std::size_t c = 0; c < cells; ++c) count[c + 1] += count[c];
  g.start = count;
  g.items.resize(count[cells]);
  for (std::uint32_t k : items) for_cells(tris_[k], [&](std::size_t c) { g.items[count[c]++] = k; });
  g.finer.assign(cells, -1);
  return g;
}

/// Gives each crowded cell of grid g a finer grid over the cell, where that
/// spreads its triangles (not where they all cover the cell).
void MeshLocator::refine(std::size_t g, int depth) {
  if (depth >= kFinerLevels) return;
  for (std::size_t c = 0; c < grids_[g].finer.size(); ++c) {
    const std::span<const std::uint32_t> items = grids_[g].cell_items(c);
    if (items.size() <= kCellLimit) continue;
    const Grid& parent = grids_[g];
    const int n = parent.n;
    const Vec2 size{(parent.hi.x - parent.lo.x) / n, (parent.hi.y - parent.lo.y) / n};
    const Vec2 lo{parent.lo.x + size.x * double(c % std::size_t(n)), parent.lo.y + size.y * double(c / std::size_t(n))};
    const std::vector<std::uint32_t> own(items.begin(), items.end());
    Grid finer = make_grid(lo, lo + size, own, cells_for(own.size(), kFinerCells));
    std::size_t most = 0;
    for (std::size_t d = 0; d + 1 < finer.start.size(); ++d) most = std::max<std::size_t>(most, finer.start[d + 1] - finer.start[d]);
    if (2 * most > own.size()) continue;  // they overlap the whole cell: no gain
    grids_[g].finer[c] = std::int32_t(grids_.size());
    grids_.push_back(std::move(finer));
    refine(grids_.size() - 1, depth + 1);
  }
}

/// The items of the finest non-empty cell holding x.
std::span<const std::uint32_t> MeshLocator::finest_items(const Vec2& x) const {
  if (grids_.empty()) return {};
  const Grid* g = &grids_[0];
  std::size_t c = g->cell(x);
  std::span<const std::uint32_t> items = g->cell_items(c);
  while (g->finer[c] >= 0) {
    g = &grids_[std::size_t(g->finer[c])];
    c = g->cell(x);
    if (g->cell_items(c).empty()) break;
    items = g->cell_items(c);
  }
  return items;
}

std::pair<int, int> MeshLocator::Grid::cell_ij(const Vec2& x) const {
  auto axis = [&](double v, double a, double b) {
    const double s = b > a ? (v - a) / (b - a) : 0;
    return std::clamp(int(std::floor(s * n)), 0, n - 1);
  };
  return {axis(x.x, lo.x, hi.x), axis(x.y, lo.y, hi.y)};
}

std::size_t MeshLocator::Grid::cell(const Vec2& x) const {
  const auto [i, j] = cell_ij(x);
  return std::size_t(j) * std::size_t(n) + std::size_t(i);
}

std::span<const std::uint32_t> MeshLocator::Grid::cell_items(std::size_t c) const {
  return {items.data() + start[c], start[c + 1] - start[c]};
}

}  // namespace penumbra
