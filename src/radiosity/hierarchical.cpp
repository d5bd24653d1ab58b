// Hierarchical radiosity for the indirect light (Hanrahan, Salzman &
// Aupperle 1991, "A rapid hierarchical radiosity algorithm").
//
// Each polygon is split into triangles (its roots); an element splits in two
// across its longest edge (bisection keeps the shapes of the roots, so no
// slivers appear however deep it goes). Links between elements are refined
// with the BF oracle: a link whose transported power rho_p * R_q * F_pq * A_p
// exceeds epsilon of the total reflected power is refined by splitting the
// element that looks bigger from the other (the larger area: F_pq A_p =
// F_qp A_q), until both are at the size floor. Where the pair may be
// occluded, visibility is the fraction of shadow rays between random points
// of the two elements that get through; unoccluded pairs (the shaft table)
// and element pairs whose rays' capsule misses every candidate occluder cast
// none. Factors are the exact point-to-triangle factors from the receiver's
// centroid, so the factors out of any point of a closed, unoccluded room sum
// to exactly 1 at any depth of the hierarchy.
//
// Direct light is not transported here: it is exact at the display vertices,
// and each element reflects the mean of the exact direct irradiance over it
// (adaptive quadrature of the display mesh's interpolant). The solve gathers
// R = rho (H_direct + sum over links of F V R_source) by Jacobi sweeps at the
// leaves, from their own and their ancestors' links, and pulls R up; Jacobi
// keeps the result independent of the thread count. Rounds of refinement
// then use the solved radiosities, as HSA91's BF refinement does.
//
// Display: a mesh vertex lies in one leaf; its indirect irradiance is the sum,
// over the links of that leaf and of its ancestors, of the exact factor from
// the vertex itself to the source element times the link's visibility and the
// source's radiosity. Lischinski, Tampieri & Greenberg 1993 separate the
// solution mesh from the display mesh the same way.
#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <memory>
#include <mutex>

#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include "geometry/mesh.h"
#include "geometry/polygon.h"
#include "radiosity/form_factor.h"
#include "radiosity/seams.h"
#include "radiosity/shaft.h"
#include "radiosity/solver.h"
#include "scene/scene.h"
#include "util/error.h"
#include "util/log.h"
#include "util/random.h"
#include "visibility/visibility.h"

namespace penumbra {
namespace {

struct Node;

struct Link {
  const Node* source;
  double factor;      // exact unoccluded factor from the receiver's centroid
  double visibility;  // fraction of the shadow rays that got through
  bool occludable = false;  // visibility came from rays (something may block)
};

struct Node {
  std::array<Vec3, 3> corner;  // counter-clockwise seen from the front
  Vec3 centroid;
  double area = 0, radius = 0, longest = 0;
  int polygon = -1;
  std::uint64_t key = 0;  // deterministic id: seeds the shadow rays
  RgbD rho, direct;       // direct: mean irradiance over the element
  std::array<RgbD, 2> half_direct;  // its integrals over the two halves
  int child_index = 0;
  RgbD reflected;         // R = B - E, the mean over the element
  RgbD indirect;          // H from the links (last sweep; the mean, above the leaves)
  RgbD next;              // Jacobi scratch
  std::vector<Link> links;  // as refined: to this element, from sources at any level
  std::vector<Link> flat;   // leaves: own and ancestors' links, factors from here
  Node* parent = nullptr;
  std::array<std::unique_ptr<Node>, 2> kid;
  std::once_flag split_once;
  std::atomic<bool> split_done{false};
  bool splittable = false;      // above the size floor of the BF oracle
  bool straddle_splittable = false;  // may split for plane crossings (the same floor for now)

  bool leaf() const { return !split_done.load(std::memory_order_acquire); }
};

double mean(const RgbD& c) { return c.mean(); }

/// The display mesh's direct irradiance as a field: exact at its vertices,
/// linear over its triangles (which follow every shadow boundary), found by
/// a uniform grid per polygon. Quadrature over hierarchy elements reads it
/// instead of recomputing visibility: cheap, and consistent with what the
/// vertices show.
class DirectField {
 public:
  DirectField(const Scene& scene, const Mesh& mesh, const std::vector<RgbD>& hv) : mesh_(mesh), hv_(hv) {
    grids_.resize(scene.polygons.size());
    std::vector<std::vector<std::size_t>> tris(scene.polygons.size());
    for (std::size_t t = 0; t < mesh.triangle_count(); ++t) tris[std::size_t(mesh.triangle_polygon[t])].push_back(t);
    for (std::size_t p = 0; p < grids_.size(); ++p) {
      Grid& g = grids_[p];
      g.frame = Frame::from_polygon(scene.polygons[p].vertices);
      if (tris[p].empty()) continue;
      for (std::size_t t : tris[p])
        for (int v : mesh.triangles[t]) {
          const Vec2 q = g.frame.to_local(mesh.positions[std::size_t(v)]);
          g.lo = {std::min(g.lo.x, q.x), std::min(g.lo.y, q.y)};
          g.hi = {std::max(g.hi.x, q.x), std::max(g.hi.y, q.y)};
        }
      const int side = std::clamp(int(std::sqrt(double(tris[p].size()) / 2.0)), 1, 256);
      g.nx = g.ny = side;
      g.cells.resize(std::size_t(side * side));
      for (std::size_t t : tris[p]) {
        Vec2 lo{HUGE_VAL, HUGE_VAL}, hi{-HUGE_VAL, -HUGE_VAL};
        for (int v : mesh.triangles[t]) {
          const Vec2 q = g.frame.to_local(mesh.positions[std::size_t(v)]);
          lo = {std::min(lo.x, q.x), std::min(lo.y, q.y)};
          hi = {std::max(hi.x, q.x), std::max(hi.y, q.y)};
        }
        const auto [x0, y0] = g.cell(lo);
        const auto [x1, y1] = g.cell(hi);
        for (int y = y0; y <= y1; ++y)
          for (int x = x0; x <= x1; ++x) g.cells[std::size_t(y * g.nx + x)].push_back(t);
      }
    }
  }

  /// Interpolated H at x on `polygon` (the nearest triangle's value for a
  /// point on no triangle, as on a polygon's rim).
  RgbD at(int polygon, const Vec3& x) const {
    const Grid& g = grids_[std::size_t(polygon)];
    if (g.cells.empty()) return {};
    const Vec2 q = g.frame.to_local(x);
    const auto [cx, cy] = g.cell(q);
    double best = -HUGE_VAL;
    RgbD value;
    for (std::size_t t : g.cells[std::size_t(cy * g.nx + cx)]) {
      const auto& f = mesh_.triangles[t];
      const Vec2 a = g.frame.to_local(mesh_.positions[std::size_t(f[0])]);
      const Vec2 b = g.frame.to_local(mesh_.positions[std::size_t(f[1])]);
      const Vec2 c = g.frame.to_local(mesh_.positions[std::size_t(f[2])]);
      const double twice = cross(b - a, c - a);
      if (twice == 0) continue;
      const double wa = cross(c - b, q - b) / twice, wb = cross(a - c, q - c) / twice, wc = 1 - wa - wb;
      const double worst = std::min({wa, wb, wc});
      if (worst <= best) continue;
      best = worst;
      const double ua = std::clamp(wa, 0.0, 1.0), ub = std::clamp(wb, 0.0, 1.0), uc = std::clamp(wc, 0.0, 1.0);
      value = (hv_[std::size_t(f[0])] * ua + hv_[std::size_t(f[1])] * ub + hv_[std::size_t(f[2])] * uc) /
              (ua + ub + uc);
      if (worst >= 0) break;
    }
    return value;
  }

 private:
  struct Grid {
    Frame frame;
    Vec2 lo{HUGE_VAL, HUGE_VAL}, hi{-HUGE_VAL, -HUGE_VAL};
    int nx = 0, ny = 0;
    std::vector<std::vector<std::size_t>> cells;
    std::pair<int, int> cell(const Vec2& q) const {
      const double w = std::max(hi.x - lo.x, 1e-300), h = std::max(hi.y - lo.y, 1e-300);
      return {std::clamp(int((q.x - lo.x) / w * nx), 0, nx - 1), std::clamp(int((q.y - lo.y) / h * ny), 0, ny - 1)};
    }
  };
  const Mesh& mesh_;
  const std::vector<RgbD>& hv_;
  std::vector<Grid> grids_;
};

struct Context {
  const Scene& scene;
  const Visibility& vis;
  const PairTable& pairs;
  const DirectField& direct;
  const SolverOptions& opt;
  double min_edge = 0;
  double epsilon_power = 0;  // W: links carrying less are accepted
  // Direct-light quadrature: relative and absolute (W/m^2 times area)
  // tolerances, and the edge below which it stops bisecting.
  double quadrature_relative = 2e-3, quadrature_floor = 0, quadrature_edge = 0;
  double plane_tolerance = 0;
  std::atomic<std::size_t> nodes{0};

  const Vec3& normal(const Node& n) const { return scene.polygons[std::size_t(n.polygon)].normal; }
};

using Tri = std::array<Vec3, 3>;

double tri_area(const Tri& t) { return 0.5 * length(cross(t[1] - t[0], t[2] - t[0])); }

/// The halves of a bisection across the longest edge (the same split the
/// hierarchy makes, so a node's quadrature halves are its children).
std::array<Tri, 2> halves(const Tri& t, double* longest = nullptr) {
  int k = 0;
  double best = -1;
  for (int e = 0; e < 3; ++e) {
    const double len = distance(t[std::size_t(e)], t[std::size_t((e + 1) % 3)]);
    if (len > best) { best = len; k = e; }
  }
  if (longest) *longest = best;
  const Vec3& a = t[std::size_t(k)];
  const Vec3& b = t[std::size_t((k + 1) % 3)];
  const Vec3& o = t[std::size_t((k + 2) % 3)];
  const Vec3 m = (a + b) * 0.5;
  return {{{a, m, o}, {m, b, o}}};
}

/// The integral of direct irradiance over a triangle by the degree-2 rule
/// with three interior points (Strang & Fix): no point lies on an element
/// edge or on a polygon's boundary, where contact shadows make the value
/// ambiguous.
RgbD rule(const Context& c, const Tri& t, int polygon) {
  static constexpr double kA = 2.0 / 3.0, kB = 1.0 / 6.0;
  RgbD sum;
  for (int k = 0; k < 3; ++k) {
    const Vec3 p = t[std::size_t(k)] * kA + t[std::size_t((k + 1) % 3)] * kB + t[std::size_t((k + 2) % 3)] * kB;
    sum += c.direct.at(polygon, p);
  }
  return sum * (tri_area(t) / 3.0);
}

/// Adaptive bisection quadrature of the direct light over `t`, whose rule
/// value is `whole`: shadows and the falloff under a light make one rule over
/// a big element far off (5 % of the Cornell box's absorbed power).
RgbD adapt(const Context& c, const Tri& t, const RgbD& whole, int polygon, double tol, int depth) {
  double longest = 0;
  const auto h = halves(t, &longest);
  const RgbD a = rule(c, h[0], polygon), b = rule(c, h[1], polygon);
  const RgbD both = a + b;
  if (depth <= 0 || longest < c.quadrature_edge || std::abs((both - whole).mean()) <= tol) return both;
  return adapt(c, h[0], a, polygon, tol * 0.5, depth - 1) + adapt(c, h[1], b, polygon, tol * 0.5, depth - 1);
}

/// Mean direct irradiance over the node, and the integrals over its halves
/// (its future children's, so they need not be integrated again).
void integrate_direct(const Context& c, Node& n, const RgbD* known) {
  const RgbD whole = known ? *known : rule(c, n.corner, n.polygon);
  const double tol = c.quadrature_relative * std::abs(whole.mean()) + c.quadrature_floor * n.area;
  const auto h = halves(n.corner);
  for (int i = 0; i < 2; ++i) {
    const RgbD r = rule(c, h[std::size_t(i)], n.polygon);
    n.half_direct[std::size_t(i)] = adapt(c, h[std::size_t(i)], r, n.polygon, tol * 0.5, 10);
  }
  n.direct = (n.half_direct[0] + n.half_direct[1]) / n.area;
}

void init_node(Context& c, Node& n) {
  n.centroid = (n.corner[0] + n.corner[1] + n.corner[2]) / 3.0;
  n.area = 0.5 * length(cross(n.corner[1] - n.corner[0], n.corner[2] - n.corner[0]));
  for (int k = 0; k < 3; ++k) {
    n.radius = std::max(n.radius, distance(n.corner[std::size_t(k)], n.centroid));
    n.longest = std::max(n.longest, distance(n.corner[std::size_t(k)], n.corner[std::size_t((k + 1) % 3)]));
  }
  n.splittable = n.longest > 2 * c.min_edge;
  n.straddle_splittable = n.splittable;
  n.rho = to_double(c.scene.material_of(n.polygon).reflectance);
  integrate_direct(c, n, n.parent ? &n.parent->half_direct[std::size_t(n.child_index)] : nullptr);
  const RgbD inherited = n.parent ? n.parent->indirect : RgbD{};
  n.indirect = inherited;
  n.reflected = n.rho * (n.direct + inherited);
  c.nodes.fetch_add(1, std::memory_order_relaxed);
}

/// Splits across the longest edge, once, whichever thread asks first.
void split(Context& c, Node& n) {
  if (!n.leaf()) return;
  std::call_once(n.split_once, [&] {
    const auto h = halves(n.corner);
    for (int i = 0; i < 2; ++i) {
      auto child = std::make_unique<Node>();
      child->corner = h[std::size_t(i)];
      child->polygon = n.polygon;
      child->parent = &n;
      child->child_index = i;
      child->key = hash_ids(n.key, std::uint64_t(i + 1), 0xb15ec7);
      init_node(c, *child);
      n.kid[std::size_t(i)] = std::move(child);
    }
    n.split_done.store(true, std::memory_order_release);
  });
}

Vec3 random_point(const Node& n, Rng& rng) {
  const double su = std::sqrt(rng.uniform()), v = rng.uniform();
  return n.corner[0] * (1 - su) + n.corner[1] * (su * (1 - v)) + n.corner[2] * (su * v);
}

/// Can any candidate occluder block a ray between the two elements? Every
/// such ray stays within the capsule of radius r_p + r_q around the segment
/// joining their centroids.
bool may_block(const Context& c, const Node& p, const Node& q, const std::vector<int>* occluders) {
  if (!occluders) return true;
  const Vec3 a = p.centroid, d = q.centroid - a;
  const double r = p.radius + q.radius;
  for (int o : *occluders) {
    const Bounds3& b = c.scene.polygons[std::size_t(o)].bounds;
    double t0 = 0, t1 = 1;
    bool hit = true;
    for (int k = 0; k < 3 && hit; ++k) {
      const double lo = b.lo[k] - r, hi = b.hi[k] + r;
      if (d[k] == 0) {
        hit = a[k] >= lo && a[k] <= hi;
        continue;
      }
      double u = (lo - a[k]) / d[k], v = (hi - a[k]) / d[k];
      if (u > v) std::swap(u, v);
      t0 = std::max(t0, u);
      t1 = std::min(t1, v);
      hit = t0 <= t1;
    }
    if (hit) return true;
  }
  return false;
}

/// Kernel-weighted fraction of `samples` rays from x (normal n) to random
/// points of q that get through.
double point_visibility(const Context& c, const Vec3& x, const Vec3& n, const Node& q, std::uint64_t seed) {
  const int samples = std::max(1, c.opt.visibility_samples);
  Rng rng(seed);
  const Vec3& nq = c.normal(q);
  double seen = 0, total = 0;
  for (int s = 0; s < samples; ++s) {
    const Vec3 b = random_point(q, rng);
    const Vec3 d = b - x;
    const double r2 = dot(d, d);
    const double w = r2 > 0 ? std::max(0.0, dot(n, d)) * std::max(0.0, -dot(nq, d)) / (r2 * r2) : 0.0;
    if (!(w > 0)) continue;
    total += w;
    if (!c.vis.occluded(x, b)) seen += w;
  }
  return total > 0 ? seen / total : 1.0;
}

bool occludable(const Context& c, const Node& p, const Node& q, PairClass cls) {
  return cls != PairClass::unoccluded && may_block(c, p, q, c.pairs.occluders(q.polygon, p.polygon));
}

double visibility(const Context& c, const Node& p, const Node& q, PairClass cls) {
  if (!occludable(c, p, q, cls)) return 1.0;
  // Kernel-weighted: a ray between close points, which carry most of the
  // exchange, counts more than one between far corners (an unweighted
  // fraction darkens contact regions, where the close pairs are visible).
  const int samples = std::max(1, c.opt.visibility_samples);
  Rng rng(hash_ids(p.key, q.key, 0x715));
  const Vec3 &np = c.normal(p), &nq = c.normal(q);
  double seen = 0, total = 0;
  for (int s = 0; s < samples; ++s) {
    const Vec3 a = random_point(p, rng), b = random_point(q, rng);
    const Vec3 d = b - a;
    const double r2 = dot(d, d);
    const double w = r2 > 0 ? std::max(0.0, dot(np, d)) * std::max(0.0, -dot(nq, d)) / (r2 * r2) : 0.0;
    if (!(w > 0)) continue;
    total += w;
    if (!c.vis.occluded(a, b)) seen += w;
  }
  return total > 0 ? seen / total : 1.0;  // no sample faces the other: the factor is ~0 anyway
}

/// Whether p has corners on both sides of q's plane (beyond the scene's
/// length tolerance).
bool straddles(const Context& c, const Node& p, const Node& q) {
  const Vec3& n = c.normal(q);
  const double d = dot(n, q.corner[0]);
  bool front = false, back = false;
  for (const Vec3& x : p.corner) {
    const double s = dot(n, x) - d;
    front = front || s > c.plane_tolerance;
    back = back || s < -c.plane_tolerance;
  }
  return front && back;
}

/// HSA91's Refine: link p (receiver) to q (source), or split the element
/// that subtends more and recurse. Links go to p's subtree only, so tasks
/// over different receiver roots never write the same node.
void refine(Context& c, Node& p, Node& q, PairClass cls) {
  const double f = point_front_form_factor(p.centroid, c.normal(p), q.corner, c.normal(q));
  // A receiver that straddles the source's plane (the floor around a box's
  // side) sees it from part of its area only: the centroid tells nothing.
  if (p.straddle_splittable && straddles(c, p, q)) {
    split(c, p);
    for (auto& k : p.kid) refine(c, *k, q, cls);
    return;
  }
  // A source that straddles the receiver's plane (the floor around a box,
  // seen from the box's side) shows only its front part, while its radiosity
  // is the mean over all of it (the dark floor under the box included).
  if (q.straddle_splittable && straddles(c, q, p)) {
    split(c, q);
    for (auto& k : q.kid) refine(c, p, *k, cls);
    return;
  }
  if (!(f > 0)) return;
  const double v = visibility(c, p, q, cls);
  // The error is the whole power the link could carry, visible or not: a
  // few rays that all hit an occluder do not prove the pair hidden, and
  // accepting such links darkens everything they feed (4 % of the Cornell
  // box's first bounce at 4 rays).
  const double error = mean(p.rho) * mean(q.reflected) * f * p.area;
  if (error > c.epsilon_power) {
    const bool q_first = q.area > p.area;
    Node* target = nullptr;
    if (q_first) target = q.splittable ? &q : (p.splittable ? &p : nullptr);
    else target = p.splittable ? &p : (q.splittable ? &q : nullptr);
    if (target) {
      split(c, *target);
      for (auto& k : target->kid) {
        if (target == &q) refine(c, p, *k, cls);
        else refine(c, *k, q, cls);
      }
      return;
    }
  }
  p.links.push_back({&q, f, v, occludable(c, p, q, cls)});
}

template <class F>
void visit(Node& n, F&& f) {
  f(n);
  if (!n.leaf())
    for (auto& k : n.kid) visit(*k, f);
}

/// R = rho H_direct at the leaves, averaged up: the first bounce alone.
RgbD reset_to_direct(Node& n) {
  if (n.leaf()) return n.reflected = n.rho * n.direct;
  RgbD sum;
  for (auto& k : n.kid) sum += reset_to_direct(*k) * k->area;
  return n.reflected = sum / n.area;
}

/// Pulls the leaves' R and H up: each element holds its children's mean.
void pull(Node& n) {
  if (n.leaf()) {
    n.reflected = n.next;
    return;
  }
  RgbD r, h;
  for (auto& k : n.kid) {
    pull(*k);
    r += k->reflected * k->area;
    h += k->indirect * k->area;
  }
  n.reflected = r / n.area;
  n.indirect = h / n.area;
}

struct Hierarchy {
  std::vector<std::unique_ptr<Node>> roots;
  std::vector<std::vector<Node*>> polygon_roots;
  std::vector<Node*> all;     // depth-first, root by root: a fixed order
  std::vector<Node*> leaves;  // the same order
  void collect() {
    all.clear();
    leaves.clear();
    for (auto& r : roots) visit(*r, [&](Node& n) { all.push_back(&n); });
    for (Node* n : all)
      if (n->leaf()) leaves.push_back(n);
  }
};

/// Each leaf's links and its ancestors' (together they cover every source it
/// exchanges with exactly once), with the factors taken again from the
/// leaf's own centroid. Pushing an ancestor's irradiance down instead, as
/// HSA91 do, mixes factors from different points, which need not close: a
/// furnace then gains 1.6e-3 over five bounces.
void flatten(const Context& c, Hierarchy& h) {
  tbb::parallel_for(std::size_t(0), h.leaves.size(), [&](std::size_t i) {
    Node& leaf = *h.leaves[i];
    leaf.flat.clear();
    for (const Node* n = &leaf; n; n = n->parent)
      for (const Link& l : n->links) {
        const double f = n == &leaf ? l.factor
                                    : point_front_form_factor(leaf.centroid, c.normal(leaf), l.source->corner,
                                                              c.normal(*l.source));
        if (f > 0 && l.visibility > 0) leaf.flat.push_back({l.source, f, l.visibility, l.occludable});
      }
  });
}

/// Every leaf's irradiance from its links: H_indirect, and next R.
void gather(Hierarchy& h) {
  tbb::parallel_for(std::size_t(0), h.leaves.size(), [&](std::size_t i) {
    Node& n = *h.leaves[i];
    RgbD g;
    for (const Link& l : n.flat) g += l.source->reflected * (l.factor * l.visibility);
    n.indirect = g;
    n.next = n.rho * (n.direct + g);
  });
}

/// Jacobi sweeps: `sweeps` of them, or (sweeps < 0) until the reflected power
/// changes by less than `stop` in a sweep. Returns the sweeps run.
int solve(Hierarchy& h, int sweeps, double stop, double& last_change) {
  int done = 0;
  last_change = HUGE_VAL;
  while (sweeps < 0 ? (done < 1000 && last_change > stop) : done < sweeps) {
    gather(h);
    double change = 0;
    for (Node* n : h.leaves) change += std::abs(mean(n->next) - mean(n->reflected)) * n->area;
    tbb::parallel_for(std::size_t(0), h.roots.size(), [&](std::size_t r) { pull(*h.roots[r]); });
    last_change = change;
    ++done;
  }
  return done;
}

/// The leaf whose triangle holds x (the nearest, for points on edges).
const Node* locate(const Hierarchy& h, int polygon, const Vec3& x, const Vec3& normal) {
  auto score = [&](const Node& n) {
    // Smallest barycentric coordinate, in the polygon's plane.
    double worst = HUGE_VAL;
    const double twice = dot(cross(n.corner[1] - n.corner[0], n.corner[2] - n.corner[0]), normal);
    if (twice == 0) return -HUGE_VAL;
    for (int k = 0; k < 3; ++k) {
      const Vec3& a = n.corner[std::size_t((k + 1) % 3)];
      const Vec3& b = n.corner[std::size_t((k + 2) % 3)];
      worst = std::min(worst, dot(cross(b - a, x - a), normal) / twice);
    }
    return worst;
  };
  const Node* best = nullptr;
  double best_score = -HUGE_VAL;
  for (const Node* r : h.polygon_roots[std::size_t(polygon)]) {
    const double s = score(*r);
    if (!best || s > best_score) { best = r; best_score = s; }
  }
  while (best && !best->leaf()) {
    const double s0 = score(*best->kid[0]), s1 = score(*best->kid[1]);
    best = s0 >= s1 ? best->kid[0].get() : best->kid[1].get();
  }
  return best;
}

}  // namespace

SolveResult solve_hierarchical(const Scene& scene, Mesh& mesh, const Visibility& vis,
                               const PairTable& pairs, const std::vector<RgbD>& direct_vertex,
                               const SolverOptions& opt) {
  const std::uint64_t rays0 = vis.rays_cast();
  const DirectField field(scene, mesh, direct_vertex);
  Context c{scene, vis, pairs, field, opt};
  c.min_edge = opt.min_element_edge > 0 ? opt.min_element_edge : scene.size() / 64;
  SolveResult out;
  out.method = opt.bounces >= 0 ? "hierarchical-jacobi" : "hierarchical";

  // Roots: every polygon's triangles.
  Hierarchy h;
  h.polygon_roots.resize(scene.polygons.size());
  for (std::size_t p = 0; p < scene.polygons.size(); ++p) {
    const auto& poly = scene.polygons[p].vertices;
    const auto tris = triangulate_polygon(poly);
    for (std::size_t t = 0; t < tris.size(); ++t) {
      auto n = std::make_unique<Node>();
      for (int k = 0; k < 3; ++k) n->corner[std::size_t(k)] = poly[std::size_t(tris[t][std::size_t(k)])];
      n->polygon = int(p);
      n->key = hash_ids(p, t, 0x4007);
      h.polygon_roots[p].push_back(n.get());
      h.roots.push_back(std::move(n));
    }
  }
  double emitted_power = 0, area = 0;
  for (const ScenePolygon& poly : scene.polygons) area += poly.area;
  for (int l : scene.lights) {
    const ScenePolygon& poly = scene.polygons[std::size_t(l)];
    out.emitted += scene.material_of(l).emitted_radiosity() * poly.area;
    emitted_power += scene.material_of(l).emitted_radiosity().mean() * poly.area;
  }
  // Quadrature to 0.2 % of each element's direct power, or 1e-4 of the
  // scene's mean irradiance where that is larger; no finer than an eighth
  // of the smallest element.
  c.quadrature_floor = 1e-4 * emitted_power / std::max(area, 1e-300);
  c.quadrature_edge = c.min_edge / 8;
  c.plane_tolerance = SceneTolerances::of(scene).length;
  tbb::parallel_for(std::size_t(0), h.roots.size(), [&](std::size_t r) { init_node(c, *h.roots[r]); });
  const double stop = opt.tolerance * std::max(emitted_power, 1e-300);

  double residual = 0;
  int sweeps_total = 0;
  const int rounds = opt.bounces == 0 ? 0 : std::max(1, opt.refine_rounds);
  for (int round = 0; round < rounds; ++round) {
    double reflected_power = 0;
    for (auto& r : h.roots) reflected_power += mean(r->reflected) * r->area;
    c.epsilon_power = opt.link_epsilon * std::max(reflected_power, 1e-300);
    for (Node* n : h.all) n->links.clear();
    Progress progress(fmt::format("hierarchical links (round {})", round + 1), h.roots.size());
    // Each task owns one receiver root and the links of its subtree.
    tbb::parallel_for(std::size_t(0), h.roots.size(), [&](std::size_t i) {
      Node& p = *h.roots[i];
      for (std::size_t j = 0; j < h.roots.size(); ++j) {
        Node& q = *h.roots[j];
        if (q.polygon == p.polygon) continue;
        const PairClass cls = pairs(q.polygon, p.polygon);
        if (cls != PairClass::culled && cls != PairClass::umbra) refine(c, p, q, cls);
      }
      progress.advance();
    });
    progress.done();
    h.collect();
    flatten(c, h);
    {
      std::size_t flat = 0;
      for (Node* n : h.leaves) flat += n->flat.size();
      log_debug("hierarchical round {}: {} elements, {} leaves, {} leaf links", round + 1, h.all.size(),
                h.leaves.size(), flat);
    }
    if (opt.bounces >= 0) {
      // The display vertices gather the last bounce themselves, so bounce
      // N needs N - 1 sweeps from the first.
      for (auto& r : h.roots) reset_to_direct(*r);
      sweeps_total += solve(h, opt.bounces - 1, 0, residual);
    } else {
      // Elements split in this round start from their parent's state; make
      // every element the mean of its leaves before the first gather.
      for (Node* n : h.leaves) n->next = n->reflected;
      for (auto& r : h.roots) pull(*r);
      sweeps_total += solve(h, -1, stop, residual);
    }
  }
  out.iterations = sweeps_total;
  out.residual = emitted_power > 0 && rounds > 0 ? residual / emitted_power : 0.0;

  // Display vertices gather from their leaf's and its ancestors' links.
  const std::size_t nv = mesh.vertex_count();
  std::vector<RgbD> indirect(nv);
  const double inside = 1e-7 * scene.size();
  tbb::parallel_for(std::size_t(0), nv, [&](std::size_t v) {
    if (rounds == 0) return;
    const int p = mesh.vertex_polygon[v];
    const Vec3& nrm = scene.polygons[std::size_t(p)].normal;
    Vec3 x = mesh.positions[v] + mesh.side_of(v) * inside;
    const Node* leaf = locate(h, p, x, nrm);
    if (!leaf) return;
    // A millionth of the way into the leaf: at a corner or on an edge of the
    // polygon the factor to each source triangle is a one-sided limit whose
    // direction depends on that triangle, and the limits need not sum to the
    // closure of a room (a furnace corner gets 0.984 instead of 1).
    x = x + (leaf->centroid - x) * 1e-6;
    // Where something may block a link, the vertex casts its own rays: the
    // element-to-element fraction would carry the shadow of the part of a
    // leaf under a box to the vertex beside it (a dark band along contacts).
    RgbD hi;
    for (const Node* n = leaf; n; n = n->parent)
      for (const Link& l : n->links) {
        const double f = point_front_form_factor(x, nrm, l.source->corner, c.normal(*l.source));
        if (!(f > 0)) continue;
        const double vis = l.occludable ? point_visibility(c, x, nrm, *l.source, hash_ids(v, l.source->key, 0x7e47))
                                        : l.visibility;
        hi += l.source->reflected * (f * vis);
      }
    indirect[v] = hi;
  });
  average_indirect_across_seams(scene, mesh, indirect);
  mesh.radiosity.assign(nv, Rgb{});
  for (std::size_t v = 0; v < nv; ++v) {
    const Material& m = scene.material_of(mesh.vertex_polygon[v]);
    const RgbD b = m.emitted_radiosity() + to_double(m.reflectance) * (direct_vertex[v] + indirect[v]);
    if (!b.finite()) throw RunError(fmt::format("non-finite radiosity at vertex {}", v));
    mesh.radiosity[v] = to_float(b);
  }

  // Energy: what the leaves absorb; what escapes is the direct light that
  // lands nowhere plus the reflected power that no link carries.
  // The vertices' gather above is one more bounce than the sweeps ran:
  // gather it on the elements too, so that the energy account matches.
  if (h.all.empty()) h.collect();
  gather(h);
  RgbD landed, leaving, arriving;
  for (Node* n : h.all) out.links += n->links.size();
  for (Node* n : h.leaves) {
    ++out.elements;
    arriving += n->indirect * n->area;
    out.absorbed += (RgbD(1.0) - n->rho) * (n->direct + n->indirect) * n->area;
    landed += n->direct * n->area;
    leaving += n->reflected * n->area;
  }
  auto positive = [](const RgbD& x) { return RgbD(std::max(0.0, x.r), std::max(0.0, x.g), std::max(0.0, x.b)); };
  out.escaped = positive(out.emitted - landed) + positive(leaving - arriving);
  out.nodes = c.nodes.load();
  out.rays = vis.rays_cast() - rays0;
  return out;
}

}  // namespace penumbra
