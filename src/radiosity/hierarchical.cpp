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
// Along a contact line (a box standing on a floor) the BF oracle is not
// enough: each link there carries little power, but the two surfaces light
// each other with a logarithmic profile; pairs across the line also refine
// while the factor between them is large (kContactFactor).
//
// Direct light is not transported here: it is exact at the display vertices,
// and each element reflects the mean of the exact direct irradiance over it
// (adaptive quadrature of the display mesh's interpolant). The solve gathers
// R = rho (H_direct + sum over links of F V R_source) by Jacobi sweeps at the
// leaves, from their own and their ancestors' links, and pulls R up; Jacobi
// keeps the result independent of the thread count. Rounds of refinement
// then use the solved radiosities, as HSA91's BF refinement does.
//
// Clusters (Smits, Arvo & Greenberg 1994; Sillion 1995): a volume hierarchy
// over the root triangles; initial linking refines every root against the
// whole scene's cluster, so a far group of polygons whose power bound is
// small is one source, and no pair of roots is visited unless the light
// between them needs it.
//
// Enclosed area (the floor under a box standing on it, the ceiling over a
// lamp hung just under it) receives and sends nothing. An element that
// straddles it spreads its lit part's light over it, and shadow rays drawn
// from random points of the whole element find it hidden once more, so
// every exchange lost the lit part's light in proportion to the enclosed
// area. Each element marks the enclosed cells of an 8 x 8 subdivision
// (tested at 4 x 4 first: most elements are wholly open), draws its shadow
// rays from the open ones (an element with children, from its leaves) and
// gathers in proportion to its open area (Node::open_cells).
//
// Sources send a linear radiosity, not their mean: after every sweep each
// element fits a slope to its leaves' R (least squares, limited so that it
// stays non-negative; a leaf's is its direct light's), and a link carries
// the first moment of the factor over its source besides the factor. With means alone a
// coarse source sends each receiver the same share of its bright and dark
// parts; across a room the bright middle of a floor element sees more of
// the far room than its rim by a wall, and 1.2 % of a closed room's light
// went missing. Near a source (within 2 of its radii) its children are
// gathered instead.
//
// Display: a mesh vertex lies in one leaf; its indirect irradiance is the sum,
// over the links of that leaf and of its ancestors, of the exact factor from
// the vertex itself to the source element times the link's visibility and the
// source's radiosity (linear, as above). Lischinski, Tampieri & Greenberg 1993
// separate the solution mesh from the display mesh the same way.
#include <algorithm>
#include <array>
#include <atomic>
#include <bit>
#include <cmath>
#include <limits>
#include <memory>
#include <optional>
#include <mutex>
#include <span>

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include "geometry/box_tree.h"
#include "geometry/mesh.h"
#include "geometry/mesh_locator.h"
#include "geometry/polygon.h"
#include "radiosity/form_factor.h"
#include "radiosity/seams.h"
#include "visibility/shaft.h"
#include "radiosity/solvers.h"
#include "scene/scene.h"
#include "util/error.h"
#include "util/log.h"
#include "util/random.h"
#include "visibility/estimate.h"
#include "visibility/visibility.h"

namespace penumbra {
namespace {

struct Node;
struct Cluster;

/// The first moment of a factor over its source (triangle_factor_moment) in
/// the source polygon's frame, paired with the source's radiosity slope.
using Moment = std::array<float, 2>;

/// 16 bytes: there are tens of millions (19,794 box polygons: 46 M), so
/// the flag rides in the low bit of the source's address (a Node is
/// aligned to 8), and the factor is a float, as in the leaves' lists.
class Link {
 public:
  Link(const Node* source, double factor, double visibility, bool occludable)
      : factor(float(factor)),
        visibility(float(visibility)),
        source_(reinterpret_cast<std::uintptr_t>(source) | std::uintptr_t(occludable)) {}
  const Node& source() const { return *reinterpret_cast<const Node*>(source_ & ~std::uintptr_t(1)); }
  /// The visibility came from rays (something may block).
  bool occludable() const { return (source_ & 1) != 0; }

  float factor;      // unoccluded factor from the receiver's centroid (factor_to)
  float visibility;  // fraction of the shadow rays that got through

 private:
  std::uintptr_t source_;
};

/// The visibility of a link or cluster link made but not yet measured
/// (measure_visibility).
constexpr double kPending = -1;

/// One source element as a leaf's centroid gathers it in the sweeps, with
/// its link's visibility V folded in: the source (Node::id) sends R F V.
/// In float, the source by index: 8 bytes (there are tens of millions; the
/// factors' closure in a room moves by 1e-7 in float).
struct FlatLink {
  std::uint32_t source;
  float factor;  // unoccluded factor from the leaf's centroid, times V
};

/// The same for a source whose radiosity slope the leaf reads: it sends
/// R F V + g . M V (sent). 12 bytes: the first moment M of the factor over
/// the source, taken about its centroid, is at most F times the source's
/// radius r in length, so it is kept as M / (F r) in 16 bits a component
/// (within 2e-5 of F r: a part in 50,000 of what the slope sends).
struct SlopedLink {
  static constexpr double kScale = 32767;
  SlopedLink(std::uint32_t source, double factor, const Moment& m, double radius)
      : source(source), factor(float(factor)) {
    const double unit = factor * radius;
    for (std::size_t k = 0; k < 2; ++k)
      q[k] = unit > 0 ? std::int16_t(std::lround(std::clamp(double(m[k]) / unit, -1.0, 1.0) * kScale)) : 0;
  }
  /// The moment, given the source's radius.
  Moment moment(double radius) const {
    const double unit = double(factor) * radius / kScale;
    return {float(q[0] * unit), float(q[1] * unit)};
  }
  std::uint32_t source;
  float factor;  // unoccluded factor from the leaf's centroid, times V
  std::array<std::int16_t, 2> q;
};

/// The subdivisions that test for enclosure: every element first at 4 x 4
/// (16 cells); one whose cells disagree (it straddles the edge of an
/// enclosure) again at 8 x 8, whose 64 cells Node::open_cells records.
constexpr int kCoarseSide = 4;
constexpr int kCellSide = 8;
constexpr int kCells = kCellSide * kCellSide;
constexpr std::uint64_t kAllOpen = ~std::uint64_t(0);

struct Node {
  std::array<Vec3, 3> corner;  // counter-clockwise seen from the front
  Vec3 centroid;
  double area = 0, radius = 0, longest = 0;
  int polygon = -1;
  std::uint64_t key = 0;  // deterministic id: seeds the shadow rays
  RgbD rho, direct;       // direct: mean irradiance over the element
  std::array<RgbD, 2> half_direct;  // its integrals over the two halves
  int child_index = 0;
  bool bisected = true;   // made by bisecting its parent (else by a contact plane's cut)
  RgbD reflected;         // R = B - E, the mean over the element
  /// Per channel, the gradient of the least-squares linear fit of the
  /// leaves' R over the element, in its polygon's frame; at a leaf, its direct
  /// light's (direct_slope).
  std::array<Vec2, 3> slope{};
  RgbD indirect;          // H from the links (last sweep; the mean, above the leaves)
  RgbD next;              // Jacobi scratch
  std::vector<Link> links;  // as refined: to this element, from sources at any level
  std::vector<FlatLink> flat;  // leaves: own and ancestors' links, factors from here
  std::vector<SlopedLink> sloped;  // leaves: those of them that read a slope
  std::uint32_t id = 0;            // index in Hierarchy::all
  /// Links from clusters far enough to stand for all their members, with
  /// the visibility their rays found.
  std::vector<std::pair<const Cluster*, double>> cluster_links;
  Node* parent = nullptr;
  std::array<std::unique_ptr<Node>, 3> kid;  // two halves, or the up to three pieces of a cut
  int kids = 0;
  std::once_flag split_once;
  std::atomic<bool> split_done{false};
  bool splittable = false;      // above the size floor of the BF oracle
  bool on_contact = false;      // a corner on the plane of a polygon in contact with its own
  bool straddle_splittable = false;  // may split for plane crossings (the same floor for now)
  /// Of the 64 triangles of its 8 x 8 subdivision (subcell), those whose
  /// centroid is not enclosed (open_cells): light reaches the element there
  /// only and leaves it from there only.
  std::uint64_t open_cells = kAllOpen;
  /// The open area of its leaves (measure_open_area, after each linking
  /// round): where random points of the element go.
  double open_area = 0;
  /// Its leaves: [leaf_begin, leaf_end) of Hierarchy::leaves (collect).
  std::uint32_t leaf_begin = 0, leaf_end = 0;

  bool leaf() const { return !split_done.load(std::memory_order_acquire); }
  /// The fraction of its area that is open.
  double open() const { return std::popcount(open_cells) / double(kCells); }
  std::span<const std::unique_ptr<Node>> children() const { return {kid.data(), std::size_t(kids)}; }
};

static_assert(sizeof(Link) == 16 && alignof(Node) >= 2, "a Link packs its flag into the source's address");
static_assert(sizeof(SlopedLink) == 12);

double mean(const RgbD& c) { return c.mean(); }

Bounds3 bounds_of(const Node& n) {
  Bounds3 b;
  for (const Vec3& x : n.corner) b.extend(x);
  return b;
}

/// A cluster of root triangles, a node of a volume hierarchy over the whole
/// scene (Smits, Arvo & Greenberg 1994, "A clustering algorithm for
/// radiosity in complex environments"; Sillion 1995, "A unified
/// hierarchical algorithm for global illumination with scattering volumes
/// and object clusters"). A receiver far enough from it gathers from it as
/// from one source: its members, grouped by orientation, radiate as
/// Lambertian emitters from its centre.
struct Cluster {
  Vec3 centre;
  double radius = 0;
  Bounds3 box;
  std::uint64_t key = 0;
  std::array<const Cluster*, 2> sub{nullptr, nullptr};
  Node* root = nullptr;  // a leaf of the cluster tree: one root triangle
  std::vector<const Node*> members;
  std::vector<double> cdf;  // cumulative member areas, for sample points
  /// Members by orientation (cube-map cells of their normals): the
  /// area-weighted mean normal of a cell and the power R A its members
  /// reflect, refreshed after every sweep.
  struct Bin {
    Vec3 normal;
    std::vector<const Node*> members;
    RgbD power;
  };
  std::vector<Bin> bins;
  double power = 0;  // the bins' total, mean over channels
};

/// Fields on the display mesh, exact at its vertices and linear over its
/// triangles (which follow every shadow boundary), found by the mesh locator
/// of each polygon: the direct irradiance, which quadrature over hierarchy
/// elements reads instead of recomputing visibility (cheap, and consistent
/// with what the vertices show), and any other per-vertex values given.
class MeshField {
 public:
  MeshField(const Scene& scene, const Mesh& mesh, const std::vector<RgbD>& direct) : mesh_(mesh), direct_(direct) {
    std::vector<std::vector<int>> tris(scene.polygons.size());
    for (std::size_t t = 0; t < mesh.triangle_count(); ++t) tris[std::size_t(mesh.triangle_polygon[t])].push_back(int(t));
    locators_.reserve(tris.size());
    for (std::size_t p = 0; p < tris.size(); ++p)
      locators_.emplace_back(mesh, Frame::from_polygon(scene.polygons[p].vertices), tris[p]);
  }

  /// Interpolated direct irradiance at x on `polygon`.
  RgbD at(int polygon, const Vec3& x) const { return at(polygon, x, direct_); }

  /// The display vertices and weights that interpolate a per-vertex field
  /// at x on `polygon`: the triangle holding x, or for a point on none (as
  /// on a polygon's rim) the nearest triangle at the nearest point; weights
  /// all zero where the polygon has no triangle.
  struct Stencil {
    std::array<std::uint32_t, 3> v{};
    std::array<double, 3> w{};
  };
  Stencil stencil(int polygon, const Vec3& x) const {
    Stencil out;  // all weights zero: nothing to interpolate
    const MeshLocator& locator = locators_[std::size_t(polygon)];
    if (locator.empty()) return out;
    const MeshLocator::Hit hit = locator.locate(x, HUGE_VAL);
    if (hit.triangle < 0) return out;
    const auto& f = mesh_.triangles[std::size_t(hit.triangle)];
    double weight = 0;
    for (std::size_t k = 0; k < 3; ++k) {
      out.v[k] = std::uint32_t(f[k]);
      weight += (out.w[k] = std::clamp(hit.l[k], 0.0, 1.0));
    }
    for (double& w : out.w) w = weight > 0 ? w / weight : 1.0 / 3;  // a degenerate hit: the mean
    return out;
  }

  /// The interpolated `values` (one per display vertex) at x on `polygon`.
  RgbD at(int polygon, const Vec3& x, std::span<const RgbD> values) const {
    const Stencil st = stencil(polygon, x);
    RgbD value;
    for (std::size_t k = 0; k < 3; ++k)
      if (st.w[k] > 0) value += values[st.v[k]] * st.w[k];
    return value;
  }

 private:
  const Mesh& mesh_;
  const std::vector<RgbD>& direct_;
  std::vector<MeshLocator> locators_;
};

/// The leaves in the hierarchy's order (a subtree's are contiguous) and
/// the running sum of their open areas, so that a random leaf of an
/// element, each as likely as its open area, is one binary search in a
/// flat array. Descending by the children's open areas picks the same
/// distribution, but each level is a cache miss on a large node: at 3,001
/// box polygons the descent was a tenth of the run.
struct OpenLeaves {
  std::span<Node* const> leaves;
  std::vector<double> cdf;  // cdf[i] = open area of leaves [0, i)
};

struct Context {
  const Scene& scene;
  const Visibility& vis;
  const PairTable& pairs;
  const MeshField& direct;  // and the display mesh's other fields
  const SolverOptions& opt;
  double min_edge = 0;
  double epsilon_power = 0;  // W: links carrying less are accepted
  /// Per polygon, the polygons whose planes it must not straddle: those
  /// touching it where it reaches across their plane (contact_polygons).
  std::vector<std::vector<int>> contacts{};
  /// Per polygon, the other side of each of its contacts (either way round,
  /// ascending): elements on their planes refine down to contact_edge.
  std::vector<std::vector<int>> touching{};
  /// Per polygon, box trees over the bounds of the polygons on its two
  /// lists above (items: positions in the list). A floor under thousands of
  /// boxes touches thousands of polygons, and each of its elements, as it
  /// was made, split or linked, scanned them all: a sixth of the linking of
  /// 9,842 box polygons.
  std::vector<BoxTree> contact_trees{}, touching_trees{};
  double contact_edge = 0;
  // Direct-light quadrature: relative and absolute (W/m^2 times area)
  // tolerances, and the edge below which it stops bisecting.
  double quadrature_relative = 2e-3, quadrature_floor = 0, quadrature_edge = 0;
  double plane_tolerance = 0;
  double side_offset = 0;  // enclosure rays start this far in front of their surface
  /// Per polygon, whether it takes part in a pair that may be occluded: a
  /// point of one that does not is never enclosed where that would matter
  /// (each exchange it has is unoccluded, or nothing), and casts no ray.
  std::vector<bool> occludable{};
  std::vector<Frame> frames{};  // per polygon: the axes of radiosity slopes
  OpenLeaves open{};            // where random points of elements go (index_open_leaves)
  std::atomic<std::size_t> nodes{0};
  int round = 0;  // of refinement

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

/// The three interior points of the degree-2 rule on a triangle (Strang &
/// Fix): each corner's weight 2/3 in one of them, the others' 1/6. No point
/// lies on an element edge or on a polygon's boundary, where contact
/// shadows make the value ambiguous.
std::array<Vec3, 3> rule_points(const Tri& t) {
  static constexpr double kA = 2.0 / 3.0, kB = 1.0 / 6.0;
  std::array<Vec3, 3> out;
  for (std::size_t k = 0; k < 3; ++k) out[k] = t[k] * kA + t[(k + 1) % 3] * kB + t[(k + 2) % 3] * kB;
  return out;
}

/// The integral of direct irradiance over a triangle by that rule.
RgbD rule(const Context& c, const Tri& t, int polygon) {
  RgbD sum;
  for (const Vec3& p : rule_points(t)) sum += c.direct.at(polygon, p);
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

/// Whether the point lies on the plane of a polygon in contact with
/// `polygon`, within that polygon's bounds: the contact line runs there, and
/// nowhere else along the plane (a box's side plane crosses the whole floor).
bool on_contact_plane(const Context& c, int polygon, const Vec3& x) {
  const auto& touching = c.touching[std::size_t(polygon)];
  Bounds3 point;
  point.extend(x);
  bool on = false;
  c.touching_trees[std::size_t(polygon)].query(
      [&](const Bounds3& b) { return b.overlaps(point, c.plane_tolerance); },
      [&](int i) {
        const ScenePolygon& o = c.scene.polygons[std::size_t(touching[std::size_t(i)])];
        on = std::abs(o.plane.signed_distance(x)) <= c.plane_tolerance;
        return !on;
      });
  return on;
}

/// Whether a corner of n lies on the plane of a polygon in contact with n's
/// polygon: the element borders the contact line, where the indirect light
/// has a logarithmic profile and the BF oracle may refine below min_edge.
bool on_contact_plane(const Context& c, const Node& n) {
  for (const Vec3& x : n.corner)
    if (on_contact_plane(c, n.polygon, x)) return true;
  return false;
}

/// Rays per test point of enclosed_point: a point is open when one of them
/// gets out, so an open point costs one ray, most often.
constexpr int kEnclosureRays = 4;

/// Whether the point x of n is enclosed: each of a few cosine-distributed
/// rays from it meets the back of a polygon (the floor under a box standing
/// on it, the ceiling above a lamp hung just under it). No light reaches such
/// a point and none leaves it; a ray that escapes or meets a front face
/// proves it open.
bool enclosed_point(const Context& c, const Node& n, const Vec3& x, Rng& rng) {
  const Frame& f = c.frames[std::size_t(n.polygon)];  // its n is the polygon's normal
  const Vec3 from = x + f.n * c.side_offset;
  for (int k = 0; k < kEnclosureRays; ++k) {
    const double u1 = rng.uniform(), u2 = rng.uniform();
    const Vec3 d = cosine_direction(f, u1, u2);
    const Hit hit = c.vis.intersect({from, d, 0, HUGE_VAL});
    if (!hit.hit || dot(hit.geometric_normal, d) < 0) return false;
  }
  return true;
}

/// The k-th triangle of n's side x side subdivision: over the barycentric
/// grid points (i, j) / side, row by row in i, for each j the upward
/// triangle, then the downward one where there is room (row i holds
/// 2 (side - i) - 1 of them, so 2 side i - i^2 come before it).
std::array<Vec3, 3> subcell(const Node& n, int k, int side = kCellSide) {
  auto at = [&](int i, int j) {
    const double a = double(i) / side, b = double(j) / side;
    return n.corner[0] * (1 - a - b) + n.corner[1] * a + n.corner[2] * b;
  };
  int i = 0;
  while (i + 1 < side && 2 * side * (i + 1) - (i + 1) * (i + 1) <= k) ++i;
  const int offset = k - (2 * side * i - i * i), j = offset / 2;
  if (offset % 2 == 0) return {at(i, j), at(i + 1, j), at(i, j + 1)};
  return {at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)};
}

/// Whether the centroid of the k-th cell of n's side x side subdivision is
/// open (enclosed_point).
bool open_cell(const Context& c, const Node& n, int k, int side, Rng& rng) {
  const auto t = subcell(n, k, side);
  return !enclosed_point(c, n, (t[0] + t[1] + t[2]) / 3.0, rng);
}

/// The cells of n whose centroid is not enclosed. An element that straddles
/// a box's footprint or a lamp's outline holds dark, enclosed area beside
/// lit area; with its radiosity spread over both and its shadow rays drawn
/// from both, each exchange counted the enclosed part once as hidden and
/// once in the mean, and the lit part's light was lost: rooms of 300 and
/// 1,000 box polygons let 4.3 and 4.4 % of the emitted power escape. With
/// 16 cells they still let 1.7 and 2.6 % (300 and 3,001 box polygons) go
/// through the cells astride a footprint's edge, counted wholly open or
/// wholly enclosed; with 64 there, 1.1 and 1.0 %.
std::uint64_t open_cells(const Context& c, const Node& n) {
  if (!c.occludable[std::size_t(n.polygon)]) return kAllOpen;
  Rng rng(hash_ids(n.key, 0x0be9));
  int open = 0;
  for (int k = 0; k < kCoarseSide * kCoarseSide; ++k) open += open_cell(c, n, k, kCoarseSide, rng);
  if (open == kCoarseSide * kCoarseSide) return kAllOpen;
  if (open == 0) return 0;
  std::uint64_t mask = 0;
  for (int k = 0; k < kCells; ++k)
    if (open_cell(c, n, k, kCellSide, rng)) mask |= std::uint64_t(1) << k;
  return mask;
}

std::array<Vec2, 3> direct_slope(const Context& c, const Node& n);

void init_node(Context& c, Node& n) {
  n.centroid = (n.corner[0] + n.corner[1] + n.corner[2]) / 3.0;
  n.area = 0.5 * length(cross(n.corner[1] - n.corner[0], n.corner[2] - n.corner[0]));
  for (int k = 0; k < 3; ++k) {
    n.radius = std::max(n.radius, distance(n.corner[std::size_t(k)], n.centroid));
    n.longest = std::max(n.longest, distance(n.corner[std::size_t(k)], n.corner[std::size_t((k + 1) % 3)]));
  }
  n.on_contact = on_contact_plane(c, n);
  n.open_cells = open_cells(c, n);
  n.splittable = n.longest > 2 * (n.on_contact ? c.contact_edge : c.min_edge);
  n.straddle_splittable = n.splittable;
  n.rho = to_double(c.scene.material_of(n.polygon).reflectance);
  integrate_direct(c, n, n.parent && n.bisected ? &n.parent->half_direct[std::size_t(n.child_index)] : nullptr);
  const RgbD inherited = n.parent ? n.parent->indirect : RgbD{};
  n.indirect = inherited;
  n.reflected = n.rho * (n.direct + inherited);
  n.slope = direct_slope(c, n);
  c.nodes.fetch_add(1, std::memory_order_relaxed);
}

/// An element longer than this many times a contacting polygon's size is
/// bisected rather than cut by its plane: cuts of large elements by the
/// planes of small boxes leave strips across the whole floor, each cut again
/// by the next box, and slivers metres long gather hundreds of links (a
/// room of 1,000 box polygons: 4.2 M links without the rule, 2.9 M with 8,
/// 2.0 M with 2). Below 8 the elements along a foot come out shaped so that
/// the contact band of box_on_floor moves (worst 8 x 8 block 4.6 -> 5.4 %);
/// at 8 the Cornell box and box_on_floor images do not change (the table
/// room's 8 x 8 block error goes 0.96 -> 0.95 %).
constexpr double kCutScale = 8;

/// The first contact plane of n's polygon that n straddles where the
/// contacting polygon stands (their bounds meet), or null; planes of
/// polygons much smaller than n wait until bisection brings n near their
/// size. Away from the contacting polygon the plane divides nothing: the
/// light on either side is the same.
const Plane* straddled_contact(const Context& c, const Node& n) {
  const Bounds3 box = bounds_of(n);
  const auto& contacts = c.contacts[std::size_t(n.polygon)];
  int first = -1;  // position in the list: the first that qualifies, whatever the tree's order
  c.contact_trees[std::size_t(n.polygon)].query(
      [&](const Bounds3& b) { return b.overlaps(box, c.plane_tolerance); },
      [&](int i) {
        const ScenePolygon& o = c.scene.polygons[std::size_t(contacts[std::size_t(i)])];
        if ((first < 0 || i < first) && n.longest <= kCutScale * length(o.bounds.diagonal()) &&
            straddles(n.corner, o.plane, c.plane_tolerance))
          first = i;
        return true;
      });
  return first < 0 ? nullptr : &c.scene.polygons[std::size_t(contacts[std::size_t(first)])].plane;
}

/// The triangle cut by the plane: the fans of its parts on either side
/// (a triangle and a quadrilateral: three triangles), counter-clockwise.
std::vector<Tri> cut(const Context& c, const Tri& t, const Plane& plane) {
  std::vector<Tri> out;
  for (const Plane& side : {plane, Plane{plane.normal * -1.0, -plane.offset}}) {
    const std::vector<Vec3> part = clip_polygon(t, side, c.plane_tolerance);
    for (std::size_t k = 1; k + 1 < part.size(); ++k)
      if (tri_area({part[0], part[k], part[k + 1]}) > 0) out.push_back({part[0], part[k], part[k + 1]});
  }
  return out;
}

/// Splits once, whichever thread asks first, the same way whoever asks: an
/// element that straddles a contact plane of its polygon (the floor across
/// the foot of a box's side) is cut by the first such plane exactly, so no
/// element reaches across a contact line; any other splits across its
/// longest edge.
void split(Context& c, Node& n) {
  if (!n.leaf()) return;
  std::call_once(n.split_once, [&] {
    const Plane* contact = straddled_contact(c, n);
    const auto h = halves(n.corner);
    const std::vector<Tri> pieces = contact ? cut(c, n.corner, *contact) : std::vector<Tri>{h[0], h[1]};
    for (std::size_t i = 0; i < pieces.size() && i < n.kid.size(); ++i) {
      auto child = std::make_unique<Node>();
      child->corner = pieces[i];
      child->polygon = n.polygon;
      child->parent = &n;
      child->child_index = int(i);
      child->bisected = !contact;
      child->key = hash_ids(n.key, std::uint64_t(i + 1), contact ? 0xc07ac7 : 0xb15ec7);
      init_node(c, *child);
      n.kid[i] = std::move(child);
      ++n.kids;
    }
    n.split_done.store(true, std::memory_order_release);
  });
}

Vec3 random_point(const std::array<Vec3, 3>& t, Rng& rng) {
  const double su = std::sqrt(rng.uniform()), v = rng.uniform();
  return t[0] * (1 - su) + t[1] * (su * (1 - v)) + t[2] * (su * v);
}

/// A leaf of n, each as likely as its open area (leaves are cut exactly at
/// a footprint's edge, their cells are finer than n's); the first where
/// none is open.
const Node& open_leaf(const OpenLeaves& open, const Node& n, Rng& rng) {
  const auto b = std::ptrdiff_t(n.leaf_begin), e = std::ptrdiff_t(n.leaf_end);
  const double lo = open.cdf[std::size_t(b)], hi = open.cdf[std::size_t(e)];
  if (!(hi > lo)) return *open.leaves[std::size_t(b)];
  // Below hi, so that rounding never lands on a closed leaf at the end.
  const double x = std::min(lo + rng.uniform() * (hi - lo), std::nextafter(hi, lo));
  const auto it = std::upper_bound(open.cdf.begin() + b + 1, open.cdf.begin() + e, x);
  return *open.leaves[std::size_t(it - open.cdf.begin() - 1)];
}

/// A random point of n's open part (its open cells, each as likely: they
/// have the same area), for shadow rays: so the visibility between two
/// elements is that between their open parts, which the transport
/// F V R needs when R, the mean, stands for the open part's R times open.
/// An element with children draws from its leaves, by open area: its own
/// cells straddle the footprints inside it, and rays from their enclosed
/// parts found hidden light that the leaves (cut at the footprints) do not
/// hold (a room of 3,001 box polygons: every link's transport from the
/// floor 3 % short against Monte Carlo). An element with no open cell
/// gives its centroid (its light is zero).
Vec3 random_point(const Context& c, const Node& element, Rng& rng) {
  const Node& n = element.leaf() ? element : open_leaf(c.open, element, rng);
  if (n.open_cells == kAllOpen) return random_point(n.corner, rng);
  const int count = std::popcount(n.open_cells);
  if (count == 0) return n.centroid;
  std::uint64_t bits = n.open_cells;
  for (int pick = std::min(count - 1, int(rng.uniform() * count)); pick > 0; --pick) bits &= bits - 1;
  return random_point(subcell(n, std::countr_zero(bits)), rng);
}

/// Beyond this many of a source's radii its factor is Radon's degree-5 rule
/// (far_triangle_form_factor): the error falls as (R/d)^6, at most 1.4e-6
/// of the factor here (FarTriangleFormFactor's test), for a quarter of the
/// exact contour integral's cost; nearer, the contour integral.
constexpr double kRadonRadii = 8;

/// The unoccluded factor from x (normal n) to the element s, at distance d
/// from its centroid.
double factor_to(const Context& c, const Vec3& x, const Vec3& n, const Node& s, double d) {
  return d > kRadonRadii * s.radius ? far_triangle_form_factor(x, n, s.corner, c.normal(s))
                                    : point_front_form_factor(x, n, s.corner, c.normal(s));
}

/// Whether something may block rays between the elements: the pair is not
/// unoccluded and a candidate occluder meets the capsule around their
/// centroids.
bool occludable(const Context& c, const Node& p, const Node& q, PairClass cls) {
  return cls != PairClass::unoccluded &&
         c.pairs.capsule_may_block(q.polygon, p.polygon, p.centroid, q.centroid, p.radius + q.radius);
}

/// Kernel-weighted fraction of rays between random points of p and q that
/// get through (seeded by the pair: the same whenever it is asked).
double visibility(const Context& c, const Node& p, const Node& q) {
  Rng rng(hash_ids(p.key, q.key, 0x715));
  return weighted_visibility(
      c.vis, [&](Rng& r) { return random_point(c, p, r); }, c.normal(p), [&](Rng& r) { return random_point(c, q, r); },
      c.normal(q), c.opt.visibility_samples, rng);
}

/// Whether p has corners on both sides of q's plane (beyond the scene's
/// length tolerance).
bool straddles(const Context& c, const Node& p, const Node& q) {
  return straddles(p.corner, Plane::through(q.corner[0], c.normal(q)), c.plane_tolerance);
}

/// Whether n must split before it exchanges with `other`: it straddles the
/// other's plane and is above the size floor, or that plane is one of its
/// polygon's contact planes, where a straddling element would mix the lit
/// part with the dark one (the footprint under a box) at any size.
bool must_split(const Context& c, const Node& n, const Node& other) {
  if (!straddles(c, n, other)) return false;
  if (n.straddle_splittable) return true;
  const auto& contacts = c.contacts[std::size_t(n.polygon)];
  if (!std::binary_search(contacts.begin(), contacts.end(), other.polygon)) return false;
  // Only where the contact is (split cuts by the planes whose polygons'
  // bounds meet the element's, so it ends).
  return c.scene.polygons[std::size_t(other.polygon)].bounds.overlaps(bounds_of(n), c.plane_tolerance);
}

/// Pairs across a contact line (one element on it, the polygons touching)
/// refine, the larger element first, while the factor from the receiver's
/// centroid exceeds this, down to the contact size floor: light there has
/// the logarithmic profile of the two surfaces' mutual exchange, which the
/// BF oracle leaves coarse because each link carries little power. At 0.02
/// box_on_floor's worst foot strip goes from 10.9 to 4.8 % off the path
/// tracer and the Cornell box's worst 8 x 8 block from 5.13 to 4.96 %, for
/// 11 % more links; refining every contact element near the other polygon
/// (any factor) gets 4.1 % and 4.27 % for three times the links.
constexpr double kContactFactor = 0.02;

/// Whether p and q face each other across a contact line: one of them lies
/// on it and their polygons touch.
bool across_contact(const Context& c, const Node& p, const Node& q) {
  if (!p.on_contact && !q.on_contact) return false;
  const auto& t = c.touching[std::size_t(p.polygon)];
  return std::binary_search(t.begin(), t.end(), q.polygon);
}

void refine(Context& c, Node& p, Node& q, PairClass cls);

/// Splits the element that subtends more (the larger: F_pq A_p = F_qp A_q),
/// or the other where it is at its size floor, and refines the pair's
/// children; false where neither may split.
bool split_larger(Context& c, Node& p, Node& q, PairClass cls) {
  Node* target = q.area > p.area ? (q.splittable ? &q : (p.splittable ? &p : nullptr))
                                 : (p.splittable ? &p : (q.splittable ? &q : nullptr));
  if (!target) return false;
  split(c, *target);
  for (auto& k : target->children()) {
    if (target == &q) refine(c, p, *k, cls);
    else refine(c, *k, q, cls);
  }
  return true;
}

/// HSA91's Refine: link p (receiver) to q (source), or split the element
/// that subtends more and recurse. Links go to p's subtree only, so tasks
/// over different receiver roots never write the same node.
void refine(Context& c, Node& p, Node& q, PairClass cls) {
  const double f = factor_to(c, p.centroid, c.normal(p), q, distance(p.centroid, q.centroid));
  // A receiver that straddles the source's plane (the floor around a box's
  // side) sees it from part of its area only: the centroid tells nothing.
  if (must_split(c, p, q)) {
    split(c, p);
    for (auto& k : p.children()) refine(c, *k, q, cls);
    return;
  }
  // A source that straddles the receiver's plane (the floor around a box,
  // seen from the box's side) shows only its front part, while its radiosity
  // is the mean over all of it (the dark floor under the box included).
  if (must_split(c, q, p)) {
    split(c, q);
    for (auto& k : q.children()) refine(c, p, *k, cls);
    return;
  }
  if (!(f > 0)) return;
  if (f > kContactFactor && across_contact(c, p, q) && split_larger(c, p, q, cls)) return;
  // The error is the whole power the link could carry, visible or not: a
  // few rays that all hit an occluder do not prove the pair hidden, and
  // accepting such links darkens everything they feed (4 % of the Cornell
  // box's first bounce at 4 rays). So the visibility is needed only once the
  // link is accepted: a pair refined further casts no rays (it did, and
  // tested its capsule twice; 3,001 box polygons: linking 6.5 -> 6.0 s).
  const double error = mean(p.rho) * mean(q.reflected) * f * p.area;
  if (error > c.epsilon_power && split_larger(c, p, q, cls)) return;
  const bool may_block = occludable(c, p, q, cls);
  p.links.emplace_back(&q, f, may_block ? kPending : 1.0, may_block);
}

/// R = rho H_direct at the leaves, averaged up: the first bounce alone.
RgbD reset_to_direct(Node& n) {
  if (n.leaf()) return n.reflected = n.rho * n.direct;
  RgbD sum;
  for (auto& k : n.children()) sum += reset_to_direct(*k) * k->area;
  return n.reflected = sum / n.area;
}

/// Pulls the leaves' R and H up: each element holds its children's mean.
void pull(Node& n) {
  if (n.leaf()) {
    n.reflected = n.next;
    return;
  }
  RgbD r, h;
  for (auto& k : n.children()) {
    pull(*k);
    r += k->reflected * k->area;
    h += k->indirect * k->area;
  }
  n.reflected = r / n.area;
  n.indirect = h / n.area;
}

struct Hierarchy {
  std::vector<std::unique_ptr<Node>> roots;
  std::vector<std::unique_ptr<Cluster>> clusters;  // the last is the whole scene
  const Cluster* top() const { return clusters.empty() ? nullptr : clusters.back().get(); }
  std::vector<std::vector<Node*>> polygon_roots;
  std::vector<Node*> all;     // depth-first, root by root: a fixed order
  std::vector<Node*> leaves;  // the same order
  void collect() {
    all.clear();
    leaves.clear();
    for (auto& r : roots) index(*r);
    if (all.size() > std::numeric_limits<std::uint32_t>::max()) throw RunError("too many elements to index");
  }

 private:
  /// n and its subtree in depth-first order, each element's leaves a
  /// contiguous run of `leaves`.
  void index(Node& n) {
    n.id = std::uint32_t(all.size());
    all.push_back(&n);
    n.leaf_begin = std::uint32_t(leaves.size());
    if (n.leaf()) leaves.push_back(&n);
    for (auto& k : n.children()) index(*k);
    n.leaf_end = std::uint32_t(leaves.size());
  }
};

Vec2 in_frame(const Frame& f, const Vec3& d) { return {dot(d, f.u), dot(d, f.v)}; }

/// n's second moment of area about its centroid in its polygon's frame (A /
/// 12 times the sum of d d^T over the corners' offsets d, which it returns
/// in `d`), as (xx, xy, yy).
std::array<double, 3> second_moment(const Frame& frame, const Node& n, std::array<Vec2, 3>& d) {
  std::array<double, 3> i{};
  for (std::size_t k = 0; k < 3; ++k) {
    d[k] = in_frame(frame, n.corner[k] - n.centroid);
    i[0] += d[k].x * d[k].x * n.area / 12, i[1] += d[k].x * d[k].y * n.area / 12, i[2] += d[k].y * d[k].y * n.area / 12;
  }
  return i;
}

/// Per channel, g limited so that the linear R (mean r) stays non-negative
/// at the corners' offsets d (Barth & Jespersen 1989's limiter): a source
/// never sends negative light.
std::array<Vec2, 3> limited(const std::array<Vec2, 3>& g, const RgbD& r, const std::array<Vec2, 3>& d) {
  std::array<Vec2, 3> out{};
  for (std::size_t ch = 0; ch < 3; ++ch) {
    const double low = std::min({dot(g[ch], d[0]), dot(g[ch], d[1]), dot(g[ch], d[2])});
    const double mean = r[int(ch)];
    out[ch] = mean + low >= 0 ? g[ch] : (mean > 0 ? g[ch] * (mean / -low) : Vec2{});
  }
  return out;
}

/// A leaf's slope: that of its direct light's R, the linear fit through the
/// direct field at the three points of the quadrature rule (halfway from
/// the centroid to each corner; exact where the light is linear over the
/// leaf), limited on the direct R alone, so that the indirect light (a
/// constant over the leaf, never negative) keeps it valid. Along a contact
/// line the light rises steeply across the first leaves of the floor, and a
/// point on the line sees the floor's value there, not the leaf's mean (the
/// foot of a face beside a box's shadow 5 % too bright). A leaf with
/// enclosed cells has none: its mean stands for its open part's.
std::array<Vec2, 3> direct_slope(const Context& c, const Node& n) {
  if (n.open_cells != kAllOpen) return {};
  const Frame& frame = c.frames[std::size_t(n.polygon)];
  std::array<Vec2, 3> d, at;
  std::array<RgbD, 3> h;
  const auto points = rule_points(n.corner);  // halfway from the centroid to each corner
  for (std::size_t k = 0; k < 3; ++k) {
    d[k] = in_frame(frame, n.corner[k] - n.centroid);
    at[k] = in_frame(frame, points[k] - n.centroid);
    h[k] = c.direct.at(n.polygon, points[k]);
  }
  const Vec2 a = at[1] - at[0], b = at[2] - at[0];
  const double det = a.x * b.y - a.y * b.x;
  if (!(std::abs(det) > 1e-6 * (dot(a, a) + dot(b, b)))) return {};  // thinner than about 1 : 10^6
  std::array<Vec2, 3> g;
  for (std::size_t ch = 0; ch < 3; ++ch) {
    const int k = int(ch);
    const double da = h[1][k] - h[0][k], db = h[2][k] - h[0][k];
    g[ch] = Vec2{(da * b.y - db * a.y) / det, (db * a.x - da * b.x) / det} * n.rho[k];
  }
  return limited(g, n.rho * n.direct, d);
}

/// Fits n's slopes (and its descendants') to the leaves' R and returns the
/// first moment of R over n about its centroid, per channel: the children's
/// moments plus R_k A_k (c_k - c_n), exact for the leaves' linear R (a
/// leaf's moment is I g, I its second moment of area, g its direct_slope).
/// The fit solves I g = m, whose determinant must be above 1e-12 of I's
/// trace squared (a triangle thinner than about 1 : 10^6 has no slope: the
/// inverse would amplify rounding), and is limited.
std::array<Vec2, 3> fit_slope(const Context& c, Node& n) {
  std::array<Vec2, 3> m{}, d;
  const Frame& frame = c.frames[std::size_t(n.polygon)];
  const auto [ixx, ixy, iyy] = second_moment(frame, n, d);
  if (n.leaf()) {
    for (std::size_t ch = 0; ch < 3; ++ch) {
      const Vec2 g = n.slope[ch];
      m[ch] = Vec2{ixx * g.x + ixy * g.y, ixy * g.x + iyy * g.y};
    }
    return m;
  }
  n.slope = {};
  for (auto& k : n.children()) {
    const std::array<Vec2, 3> mk = fit_slope(c, *k);
    const Vec2 dk = in_frame(frame, k->centroid - n.centroid);
    for (std::size_t ch = 0; ch < 3; ++ch) m[ch] = m[ch] + mk[ch] + dk * (k->reflected[int(ch)] * k->area);
  }
  const double det = ixx * iyy - ixy * ixy;
  if (!(det > 1e-12 * (ixx + iyy) * (ixx + iyy))) return m;
  std::array<Vec2, 3> g;
  for (std::size_t ch = 0; ch < 3; ++ch)
    g[ch] = Vec2{(iyy * m[ch].x - ixy * m[ch].y) / det, (ixx * m[ch].y - ixy * m[ch].x) / det};
  n.slope = limited(g, n.reflected, d);
  return m;
}

/// Whether a slope of n moves its linear R by more than 1e-3 of its mean R
/// (in some channel) across its radius.
bool has_slope(const Node& n) {
  for (int ch = 0; ch < 3; ++ch)
    if (length(n.slope[std::size_t(ch)]) * n.radius > 1e-3 * n.reflected[ch]) return true;
  return false;
}

/// What a source sends through a factor f and its moment m: F R_c + g . m
/// per channel, the linear fit of its leaves' R integrated against the
/// kernel. A coarse source's mean alone sends each receiver the same share
/// of its bright and dark parts, whatever it sees of each; in a room the
/// brighter middle of a floor element sees more of the far room than its
/// darker rim by a wall, so the means lose light (an empty closed room,
/// 0.7 % of the reflected power; with the slopes, 0.1 %).
RgbD sent(const Node& s, double f, const Moment& m) {
  RgbD out = s.reflected * f;
  if (m[0] == 0 && m[1] == 0) return out;  // a source far off, or with no slope to read
  const Vec2 w{double(m[0]), double(m[1])};
  for (int ch = 0; ch < 3; ++ch) out[ch] += dot(s.slope[std::size_t(ch)], w);
  return out;
}

/// Each cluster's reflected power per orientation cell, from its members'
/// current (pulled) radiosities.
void refresh_clusters(Hierarchy& h) {
  tbb::parallel_for(std::size_t(0), h.clusters.size(), [&](std::size_t i) {
    Cluster& q = *h.clusters[i];
    q.power = 0;
    for (Cluster::Bin& b : q.bins) {
      b.power = {};
      for (const Node* m : b.members) b.power += m->reflected * m->area;
      q.power += mean(b.power);
    }
  });
}

/// Everything a source sends that derives from the current R: the slopes of
/// every element and the clusters' powers.
void refresh_sources(const Context& c, Hierarchy& h) {
  tbb::parallel_for(std::size_t(0), h.roots.size(), [&](std::size_t r) { fit_slope(c, *h.roots[r]); });
  refresh_clusters(h);
}

/// The cube-map cell of a unit normal: the face of its largest component
/// and a 7 x 7 grid on it (an axis-aligned normal lands in a centre cell).
int orientation_cell(const Vec3& n) {
  const double ax = std::abs(n.x), ay = std::abs(n.y), az = std::abs(n.z);
  const int axis = ax >= ay && ax >= az ? 0 : (ay >= az ? 1 : 2);
  const double major = n[axis];
  const double u = n[(axis + 1) % 3] / std::abs(major), v = n[(axis + 2) % 3] / std::abs(major);
  auto cell = [](double t) { return std::clamp(int((t + 1) * 3.5), 0, 6); };
  return ((axis * 2 + (major < 0)) * 7 + cell(u)) * 7 + cell(v);
}

/// Centre, radius, sampling and orientation cells of a cluster's members.
void describe_cluster(const Context& c, Cluster& q) {
  for (const Node* m : q.members)
    for (const Vec3& x : m->corner) q.box.extend(x);
  q.centre = (q.box.lo + q.box.hi) * 0.5;
  double area = 0;
  std::vector<std::pair<int, const Node*>> cells;
  for (const Node* m : q.members) {
    for (const Vec3& x : m->corner) q.radius = std::max(q.radius, distance(x, q.centre));
    q.cdf.push_back(area += m->area * m->open());
    cells.push_back({orientation_cell(c.normal(*m)), m});
  }
  std::stable_sort(cells.begin(), cells.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  for (std::size_t i = 0; i < cells.size(); ++i) {
    if (i == 0 || cells[i].first != cells[i - 1].first) q.bins.emplace_back();
    q.bins.back().members.push_back(cells[i].second);
    q.bins.back().normal += c.normal(*cells[i].second) * cells[i].second->area;
  }
  for (Cluster::Bin& b : q.bins) b.normal = b.normal / std::max(length(b.normal), 1e-300);
}

/// The volume hierarchy over the roots, top-down by median splits of their
/// centroids along the longest axis (ties by key: the tree depends on the
/// scene alone). Returns the cluster of `roots`.
const Cluster* build_clusters(const Context& c, Hierarchy& h, std::span<Node*> roots) {
  auto q = std::make_unique<Cluster>();
  q->members.assign(roots.begin(), roots.end());
  if (roots.size() == 1) {
    q->root = roots[0];
    q->key = roots[0]->key;
  } else {
    Bounds3 centres;
    for (const Node* r : roots) centres.extend(r->centroid);
    const Vec3 ext = centres.diagonal();
    const int axis = ext.x >= ext.y && ext.x >= ext.z ? 0 : (ext.y >= ext.z ? 1 : 2);
    const std::size_t mid = roots.size() / 2;
    std::nth_element(roots.begin(), roots.begin() + std::ptrdiff_t(mid), roots.end(), [&](const Node* a, const Node* b) {
      return a->centroid[axis] < b->centroid[axis] || (a->centroid[axis] == b->centroid[axis] && a->key < b->key);
    });
    q->sub = {build_clusters(c, h, roots.first(mid)), build_clusters(c, h, roots.subspan(mid))};
    q->key = hash_ids(q->sub[0]->key, q->sub[1]->key, 0xc105);
  }
  describe_cluster(c, *q);
  h.clusters.push_back(std::move(q));
  return h.clusters.back().get();
}

/// Sources nearer than this many of their radii are beside the point: a
/// source above the leaves is opened there (source_terms), so only leaves
/// are taken whole so near.
constexpr double kNearRadii = 2;

/// Calls emit(element, factor, moment) for each element of `source` as the
/// point x (normal n) gathers it. A point closer to the source than its size
/// sees its radiosity vary across it (the floor darkening toward a box's
/// foot, seen from just above the foot): where the source has children,
/// their own radiosities are gathered instead, down to the finest elements
/// the hierarchy made there. Farther, a source with children sends its linear
/// fit through the factor's moment. For the `display` (final radiosities),
/// beyond 4 of its radii the factor is Radon's rule (within 7e-5 there);
/// the elements' gather takes it beyond kRadonRadii only (factor_to), so
/// that a closed room still closes to 1e-6.
/// `known`: the factor from x to the source, where the caller has it (a
/// link's own receiver), or negative.
template <class Emit>
void source_terms(const Context& c, const Vec3& x, const Vec3& n, const Node& source, bool display, double known,
                  Emit&& emit) {
  const double d = distance(x, source.centroid);
  if (!source.leaf() && d < kNearRadii * source.radius) {
    for (const auto& k : source.children()) source_terms(c, x, n, *k, display, -1.0, emit);
    return;
  }
  const Vec3& m = c.normal(source);
  const bool far = d > 4 * source.radius;
  // Beyond 8 radii a source's moment is below an eighth of the slope's own
  // variation and moves nothing (an empty closed room closes to the same
  // 0.13 % with moments at every distance). A leaf's slope (its direct
  // light's, direct_slope) is fixed, so a leaf whose slope is below 1e-3 of
  // its mean across the radius is skipped, as is any such source once the
  // radiosities are final (the display): the moment would move the term by
  // less.
  const bool sloped = d < 8 * source.radius && ((!display && !source.leaf()) || has_slope(source));
  const FactorMoment fm = sloped ? triangle_factor_moment(x, n, source.corner, m) : FactorMoment{};
  double f = 0;
  if (known >= 0) f = known;
  else if (display && far) f = sloped ? fm.factor : far_triangle_form_factor(x, n, source.corner, m);
  else f = factor_to(c, x, n, source, d);
  if (!(f > 0)) return;
  const Frame& frame = c.frames[std::size_t(source.polygon)];
  const Moment moment{float(dot(fm.moment, frame.u)), float(dot(fm.moment, frame.v))};
  emit(source, f, moment, d);
}

/// Each leaf's links and its ancestors' (together they cover every source it
/// exchanges with exactly once), with the factors taken again from the
/// leaf's own centroid. Pushing an ancestor's irradiance down instead, as
/// HSA91 do, mixes factors from different points, which need not close: a
/// furnace then gains 1.6e-3 over five bounces. Elements that stopped being
/// leaves let theirs go.
void flatten(const Context& c, Hierarchy& h) {
  for (Node* n : h.all)
    if (!n->leaf()) {
      std::vector<FlatLink>().swap(n->flat);
      std::vector<SlopedLink>().swap(n->sloped);
    }
  Progress progress(fmt::format("hierarchical leaf links (round {})", c.round + 1), h.leaves.size());
  tbb::parallel_for(std::size_t(0), h.leaves.size(), [&](std::size_t i) {
    Node& leaf = *h.leaves[i];
    progress.advance();
    // Gathered in scratch lists, then copied at their exact size: grown in
    // place, the lists held half as much again as they used (1,000 box
    // polygons: 306 MB for 212).
    thread_local std::vector<FlatLink> flat;
    thread_local std::vector<SlopedLink> sloped;
    flat.clear();
    sloped.clear();
    const double open = leaf.open();  // the leaf's mean irradiance: its open part's times this
    for (const Node* n = &leaf; n; n = n->parent)
      for (const Link& l : n->links) {
        if (!(l.visibility > 0)) continue;
        source_terms(c, leaf.centroid, c.normal(leaf), l.source(), false, n == &leaf ? double(l.factor) : -1.0,
                     [&](const Node& s, double f, const Moment& m, double) {
                       const float v = float(double(l.visibility) * open), fv = float(f * double(v));
                       if (m[0] == 0 && m[1] == 0) flat.push_back({s.id, fv});
                       else sloped.emplace_back(s.id, fv, Moment{m[0] * v, m[1] * v}, s.radius);
                     });
      }
    leaf.flat = std::vector<FlatLink>(flat.begin(), flat.end());
    leaf.sloped = std::vector<SlopedLink>(sloped.begin(), sloped.end());
  });
  progress.done();
}

/// Irradiance at x (normal n) from a cluster seen as a point source at its
/// centre: each orientation cell radiates I = R A cos / pi toward x.
RgbD cluster_irradiance(const Cluster& q, const Vec3& x, const Vec3& n, double visibility) {
  const Vec3 w = x - q.centre;
  const double d2 = dot(w, w);
  if (!(d2 > 0)) return {};
  const Vec3 u = w / std::sqrt(d2);
  const double receive = std::max(0.0, -dot(n, u));
  if (!(receive > 0)) return {};
  RgbD intensity;
  for (const Cluster::Bin& b : q.bins) intensity += b.power * std::max(0.0, dot(b.normal, u));
  return intensity * (receive * visibility / (kPi * d2));
}

/// What x (normal n) gathers through the cluster links of `leaf` and its
/// ancestors.
RgbD gather_clusters(const Node& leaf, const Vec3& x, const Vec3& n) {
  RgbD g;
  for (const Node* a = &leaf; a; a = a->parent)
    for (const auto& [q, v] : a->cluster_links)
      if (v > 0) g += cluster_irradiance(*q, x, n, v);
  return g;
}

/// Every leaf's irradiance from its links: H_indirect, and next R.
void gather(const Context& c, Hierarchy& h) {
  tbb::parallel_for(std::size_t(0), h.leaves.size(), [&](std::size_t i) {
    Node& n = *h.leaves[i];
    RgbD g = gather_clusters(n, n.centroid, c.normal(n)) * n.open();
    for (const FlatLink& l : n.flat) g += h.all[l.source]->reflected * double(l.factor);
    for (const SlopedLink& l : n.sloped) {
      const Node& s = *h.all[l.source];
      g += sent(s, double(l.factor), l.moment(s.radius));
    }
    n.indirect = g;
    n.next = n.rho * (n.direct + g);
  });
}

/// Jacobi sweeps: `sweeps` of them, or (sweeps < 0) until the reflected power
/// changes by less than `stop` in a sweep. Returns the sweeps run.
int solve(const Context& c, Hierarchy& h, int sweeps, double stop, double& last_change) {
  int done = 0;
  last_change = HUGE_VAL;
  // A fixed count stops early once a sweep changes nothing: in double the
  // iterate is then a fixed point, and the remaining bounces would add
  // exactly nothing (--bounces 100000 had run 2e5 sweeps at a residual of 0).
  while (sweeps < 0 ? (done < 1000 && last_change > stop) : (done < sweeps && last_change > 0)) {
    gather(c, h);
    double change = 0;
    for (Node* n : h.leaves) change += std::abs(mean(n->next) - mean(n->reflected)) * n->area;
    tbb::parallel_for(std::size_t(0), h.roots.size(), [&](std::size_t r) { pull(*h.roots[r]); });
    refresh_sources(c, h);
    last_change = change;
    ++done;
  }
  return done;
}

/// The barycentric coordinates of x in n's triangle, in the plane of normal
/// `normal` (all zero for a degenerate triangle).
std::array<double, 3> barycentric(const Node& n, const Vec3& x, const Vec3& normal) {
  const double twice = dot(cross(n.corner[1] - n.corner[0], n.corner[2] - n.corner[0]), normal);
  std::array<double, 3> b{};
  if (twice == 0) return b;
  for (std::size_t k = 0; k < 3; ++k) {
    const Vec3& a = n.corner[(k + 1) % 3];
    const Vec3& e = n.corner[(k + 2) % 3];
    b[k] = dot(cross(e - a, x - a), normal) / twice;
  }
  return b;
}

/// The leaf whose triangle holds x (the nearest, for points on edges).
const Node* locate(const Hierarchy& h, int polygon, const Vec3& x, const Vec3& normal) {
  auto score = [&](const Node& n) {
    // Smallest barycentric coordinate, in the polygon's plane.
    const std::array<double, 3> b = barycentric(n, x, normal);
    return b == std::array<double, 3>{} ? -HUGE_VAL : std::min({b[0], b[1], b[2]});
  };
  const Node* best = nullptr;
  double best_score = -HUGE_VAL;
  for (const Node* r : h.polygon_roots[std::size_t(polygon)]) {
    const double s = score(*r);
    if (!best || s > best_score) { best = r; best_score = s; }
  }
  while (best && !best->leaf()) {
    const Node* next = nullptr;
    double next_score = -HUGE_VAL;
    for (const auto& k : best->children()) {
      const double s = score(*k);
      if (!next || s > next_score) next = k.get(), next_score = s;
    }
    best = next;
  }
  return best;
}

/// Whether some point of a's boundary on b's plane (a vertex within tol of
/// it, or where an edge crosses it) lies on b, within tol.
bool touches(const ScenePolygon& a, const ScenePolygon& b, double tol) {
  const Frame frame = Frame::from_polygon(b.vertices);
  std::vector<Vec2> loop;
  for (const Vec3& v : b.vertices) loop.push_back(frame.to_local(v));
  auto on_b = [&](const Vec3& x) {
    const Vec2 q = frame.to_local(x);
    return point_in_polygon(loop, q) || boundary_distance(loop, q) <= tol;
  };
  for (std::size_t i = 0; i < a.vertices.size(); ++i) {
    const Vec3 &x = a.vertices[i], &y = a.vertices[(i + 1) % a.vertices.size()];
    const double dx = b.plane.signed_distance(x), dy = b.plane.signed_distance(y);
    if (std::abs(dx) <= tol && on_b(x)) return true;
    if (((dx > tol && dy < -tol) || (dx < -tol && dy > tol)) && on_b(x + (y - x) * (dx / (dx - dy)))) return true;
  }
  return false;
}

struct Contacts {
  std::vector<std::vector<int>> cut;       // a touches b and b reaches across a's plane
  std::vector<std::vector<int>> touching{};  // the two sides of each such contact
};

/// The contacts: a polygon a touching b where b reaches across a's plane (a
/// box's side standing on a floor, a wall piercing it). Along such a line
/// the light on b jumps (lit floor, dark footprint), so elements of b are
/// cut by a's plane (split), and on both sides the indirect light has a
/// logarithmic profile. A floor meeting a wall at its own edge (a room's
/// corner) reaches across neither plane: no contact.
Contacts contact_polygons(const Scene& scene, const BoxTree& polygons, double tol) {
  const std::size_t n = scene.polygons.size();
  Contacts out{std::vector<std::vector<int>>(n), std::vector<std::vector<int>>(n)};
  tbb::parallel_for(std::size_t(0), n, [&](std::size_t b) {
    const ScenePolygon& pb = scene.polygons[b];
    for (const int a : polygons.collect([&](const Bounds3& box) { return box.overlaps(pb.bounds, tol); })) {
      const ScenePolygon& pa = scene.polygons[std::size_t(a)];
      if (std::size_t(a) != b && straddles(pb.vertices, pa.plane, tol) && touches(pa, pb, tol)) out.cut[b].push_back(a);
    }
    std::sort(out.cut[b].begin(), out.cut[b].end());
  });
  for (std::size_t b = 0; b < n; ++b)  // serial: the same order at any thread count
    for (int a : out.cut[b]) {
      out.touching[b].push_back(a);
      out.touching[std::size_t(a)].push_back(int(b));
    }
  for (auto& t : out.touching) {
    std::sort(t.begin(), t.end());
    t.erase(std::unique(t.begin(), t.end()), t.end());
  }
  return out;
}

/// Roots: every polygon's triangles, keyed by (polygon, triangle).
void make_roots(const Scene& scene, Hierarchy& h) {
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
}

/// The lights' power, per channel into `out.emitted`; returns its mean (W).
double emitted_power(const Scene& scene, SolveResult& out) {
  double power = 0;
  for (int l : scene.lights) {
    const ScenePolygon& poly = scene.polygons[std::size_t(l)];
    out.emitted += scene.material_of(l).emitted_radiosity() * poly.area;
    power += scene.material_of(l).emitted_radiosity().mean() * poly.area;
  }
  return power;
}

/// Quadrature to 0.2 % of each element's direct power, or 1e-4 of the
/// scene's mean irradiance where that is larger; no finer than an eighth of
/// the smallest element. Plane tests at the scene's length tolerance.
void set_tolerances(Context& c, double power) {
  double area = 0;
  for (const ScenePolygon& poly : c.scene.polygons) area += poly.area;
  c.min_edge = c.opt.min_element_edge > 0 ? c.opt.min_element_edge : c.scene.size() / 64;
  c.quadrature_floor = 1e-4 * power / std::max(area, 1e-300);
  c.quadrature_edge = c.min_edge / 8;
  c.plane_tolerance = SceneTolerances::of(c.scene).length;
  c.side_offset = SceneTolerances::of(c.scene).side_offset;
  c.occludable = c.pairs.polygons_in_partial_pairs();
  for (const ScenePolygon& poly : c.scene.polygons) c.frames.push_back(Frame::from_polygon(poly.vertices));
  Contacts contacts = contact_polygons(c.scene, c.pairs.polygon_tree(), SceneTolerances::of(c.scene).coincident);
  c.contacts = std::move(contacts.cut);
  c.touching = std::move(contacts.touching);
  auto trees = [&](const std::vector<std::vector<int>>& lists, std::vector<BoxTree>& out) {
    out.resize(lists.size());
    tbb::parallel_for(std::size_t(0), lists.size(), [&](std::size_t p) {
      std::vector<Bounds3> boxes;
      for (int o : lists[p]) boxes.push_back(c.scene.polygons[std::size_t(o)].bounds);
      out[p] = BoxTree(boxes);
    });
  };
  trees(c.contacts, c.contact_trees);
  trees(c.touching, c.touching_trees);
  // Along contacts, down to the display mesh's finest grading row.
  c.contact_edge = c.min_edge / 4;
}

/// A point of the cluster, drawn by area, with its member's normal.
SurfacePoint sample_cluster(const Context& c, const Cluster& q, Rng& rng) {
  const double pick = rng.uniform() * q.cdf.back();
  const std::size_t i = std::min(q.members.size() - 1,
                                 std::size_t(std::upper_bound(q.cdf.begin(), q.cdf.end(), pick) - q.cdf.begin()));
  return {random_point(c, *q.members[i], rng), c.normal(*q.members[i])};
}

/// Kernel-weighted visibility between p and the surfaces of q (its members
/// may hide one another); 1 where the pair table proves every member's
/// polygon unoccluded from p's (or culled), or no polygon meets the capsule
/// between them.
double cluster_visibility(const Context& c, const Node& p, const Cluster& q) {
  const bool open = std::all_of(q.members.begin(), q.members.end(), [&](const Node* m) {
    return m->polygon == p.polygon || c.pairs(m->polygon, p.polygon) != PairClass::partial;
  });
  if (open || !c.pairs.capsule_may_block(-1, p.polygon, p.centroid, q.centre, p.radius + q.radius)) return 1.0;
  Rng rng(hash_ids(p.key, q.key, 0xc1a5));
  return weighted_visibility(
      c.vis, [&](Rng& r) { return random_point(c, p, r); }, c.normal(p), [&](Rng& r) { return sample_cluster(c, q, r); },
      Vec3{}, c.opt.visibility_samples, rng);
}

/// Whether the cluster lies wholly behind p's plane (within tolerance).
bool behind(const Context& c, const Node& p, const Cluster& q) {
  const Vec3& n = c.normal(p);
  const Vec3 far{n.x >= 0 ? q.box.hi.x : q.box.lo.x, n.y >= 0 ? q.box.hi.y : q.box.lo.y,
                 n.z >= 0 ? q.box.hi.z : q.box.lo.z};
  return dot(far - p.centroid, n) <= c.plane_tolerance;
}

/// Whether receiver p may take cluster q as one source: p lies outside q's
/// bounding sphere by at least q's radius (a point source is then a fair
/// image of it) and the power q could send, rho_p P_q A_p / (pi gap^2), is
/// below epsilon.
bool accepts_cluster(const Context& c, const Node& p, const Cluster& q) {
  const double gap = distance(p.centroid, q.centre) - p.radius - q.radius;
  const double bound = mean(p.rho) * q.power * p.area / (kPi * gap * gap);
  return gap >= q.radius && bound <= c.epsilon_power;
}

void refine_from_cluster(Context& c, Node& p, const Cluster& q);

/// Opens the pair (p, cluster q) one level: p bisected where it is the
/// larger, else q's children linked.
void open_cluster(Context& c, Node& p, const Cluster& q) {
  if (p.radius > q.radius && p.splittable) {
    split(c, p);
    for (auto& k : p.children()) refine_from_cluster(c, *k, q);
    return;
  }
  for (const Cluster* sub : q.sub) refine_from_cluster(c, p, *sub);
}

/// Links receiver p to the scene below cluster q (Smits, Arvo & Greenberg
/// 1994's refinement, with clusters as sources): q stands for its members
/// where accepts_cluster says so; otherwise the bigger of the two is opened,
/// down to pairs of elements, which HSA91's element refinement takes over.
/// A cluster link whose rays were all blocked is kept (it sends nothing), so
/// a later round can still open it.
void refine_from_cluster(Context& c, Node& p, const Cluster& q) {
  if (q.root) {
    if (q.root->polygon == p.polygon) return;
    const PairClass cls = c.pairs(q.root->polygon, p.polygon);
    if (cls != PairClass::culled) refine(c, p, *q.root, cls);
    return;
  }
  if (behind(c, p, q)) return;
  if (accepts_cluster(c, p, q)) {
    p.cluster_links.push_back({&q, kPending});
    return;
  }
  open_cluster(c, p, q);
}

/// Whether refine would accept the link l of receiver p as it is, with the
/// current radiosities: its power is within epsilon, or neither element may
/// split (the contact and plane conditions depend on the geometry alone, and
/// held when the link was made).
bool keeps(const Context& c, const Node& p, const Link& l) {
  const Node& q = l.source();
  const double error = mean(p.rho) * mean(q.reflected) * double(l.factor) * p.area;
  return !(error > c.epsilon_power) || !(p.splittable || q.splittable);
}

/// HSA91's refinement of existing links after a solve (their RefineLinks):
/// each link of p's subtree that now carries more than epsilon is refined
/// further, each cluster link that no longer holds is opened; the others,
/// with their visibility, stay. Links only ever get finer, so a round costs
/// what the new radiosities ask for, not a linking from the top again.
void relink(Context& c, Node& p) {
  std::vector<std::pair<const Cluster*, double>> clusters = std::move(p.cluster_links);
  std::vector<Link> links = std::move(p.links);
  p.cluster_links.clear();
  p.links.clear();
  for (const auto& [q, v] : clusters) {
    if (accepts_cluster(c, p, *q)) {
      p.cluster_links.push_back({q, v});
      continue;
    }
    open_cluster(c, p, *q);
  }
  for (const Link& l : links) {
    if (keeps(c, p, l)) {
      p.links.push_back(l);
      continue;
    }
    // Links hold their sources const for the gathers; the hierarchy owns
    // them, and refinement may split them.
    refine(c, p, const_cast<Node&>(l.source()), c.pairs(l.source().polygon, p.polygon));
  }
  if (!p.leaf())
    for (auto& k : p.children()) relink(c, *k);
}

/// The open area of n's leaves, into Node::open_area over its subtree.
double measure_open_area(Node& n) {
  if (n.leaf()) return n.open_area = n.area * n.open();
  double sum = 0;
  for (const auto& k : n.children()) sum += measure_open_area(*k);
  return n.open_area = sum;
}

/// The leaves' open areas and their running sum (OpenLeaves), once the
/// round's refinement is done: random points of elements come from them.
void index_open_leaves(Context& c, Hierarchy& h) {
  tbb::parallel_for(std::size_t(0), h.roots.size(), [&](std::size_t r) { measure_open_area(*h.roots[r]); });
  c.open.leaves = h.leaves;
  c.open.cdf.assign(1, 0.0);
  for (const Node* n : h.leaves) c.open.cdf.push_back(c.open.cdf.back() + n->open_area);
}

/// The visibility of the links this round made (kPending), once its
/// hierarchy is complete: random points of an element then come from its
/// leaves (random_point), and each link's rays are the same whatever the
/// threads did first. Nothing in the refinement reads a visibility.
void measure_visibility(const Context& c, Hierarchy& h) {
  Progress progress(fmt::format("hierarchical link visibility (round {})", c.round + 1), h.all.size());
  tbb::parallel_for(std::size_t(0), h.all.size(), [&](std::size_t i) {
    Node& p = *h.all[i];
    for (Link& l : p.links)
      if (double(l.visibility) == kPending) l.visibility = float(visibility(c, p, l.source()));
    for (auto& [q, v] : p.cluster_links)
      if (v == kPending) v = cluster_visibility(c, p, *q);
    progress.advance();
  });
  progress.done();
}

/// HSA91's initial linking and refinement, with clusters: in the first round
/// every root receives from the whole scene's cluster, opened as the bound
/// demands, so links grow with what each receiver needs to see, not with
/// the polygons squared; later rounds refine those links with the solved
/// radiosities (relink). Each task owns one receiver root and the links of
/// its subtree.
void link(Context& c, Hierarchy& h) {
  double reflected_power = 0;
  for (auto& r : h.roots) reflected_power += mean(r->reflected) * r->area;
  c.epsilon_power = c.opt.link_epsilon * std::max(reflected_power, 1e-300);
  refresh_clusters(h);  // the bounds of refine_from_cluster; slopes are fitted before each sweep
  Progress progress(fmt::format("hierarchical links (round {})", c.round + 1), h.roots.size());
  tbb::parallel_for(std::size_t(0), h.roots.size(), [&](std::size_t i) {
    if (c.round > 0) relink(c, *h.roots[i]);
    else if (h.top()) refine_from_cluster(c, *h.roots[i], *h.top());
    progress.advance();
  });
  progress.done();
  h.collect();
  // Grown by push_back, the lists held a third more than they used.
  tbb::parallel_for(std::size_t(0), h.all.size(), [&](std::size_t i) {
    h.all[i]->links.shrink_to_fit();
    h.all[i]->cluster_links.shrink_to_fit();
  });
  index_open_leaves(c, h);
  measure_visibility(c, h);
  flatten(c, h);
  if (log_level() >= LogLevel::debug) {
    std::size_t flat = 0, sloped = 0;
    for (Node* n : h.leaves) flat += n->flat.size(), sloped += n->sloped.size();
    log_debug("hierarchical round {}: {} elements, {} leaves, {} leaf links ({} reading a slope)", c.round + 1,
              h.all.size(), h.leaves.size(), flat + sloped, sloped);
  }
}

/// The sweeps of one round: `bounces` >= 0 restarts from the direct light
/// (the display vertices gather the last bounce themselves, so bounce N
/// needs N - 1 sweeps); otherwise it converges from the current state, each
/// element first made the mean of its leaves (those split in this round
/// start from their parent's state). Returns the sweeps run.
int sweep(const Context& c, Hierarchy& h, int bounces, double stop, double& residual) {
  if (bounces >= 0) {
    for (auto& r : h.roots) reset_to_direct(*r);
    refresh_sources(c, h);
    return solve(c, h, bounces - 1, 0, residual);
  }
  for (Node* n : h.leaves) n->next = n->reflected;
  for (auto& r : h.roots) pull(*r);
  refresh_sources(c, h);
  return solve(c, h, -1, stop, residual);
}

/// One source element as a display point sees it through a link.
struct Term {
  const Node* source;
  const Link* link;
  RgbD value;     // the irradiance it sends the point, unoccluded
  bool rays;      // the point casts rays of its own (else: the link's visibility)
};

/// The terms of the point x (normal n) through link l (source_terms, with
/// Radon's rule far off). Beyond 8 radii a source is far: where the link's
/// rays all got through (or none did) the point takes the link's
/// visibility; nearer, or where the link is partly blocked, the point casts
/// rays of its own (reusing the link's value at every distance lets a shadow
/// edge of the Cornell box's blocks through: 13 % worst 8 x 8 block against
/// 5 %). A link whose rays were all blocked sends nothing to a point for
/// which its source is far: its factors are not even taken.
void add_terms(const Context& c, const Vec3& x, const Vec3& n, const Link& l, std::vector<Term>& out) {
  const Node& source = l.source();
  if (l.visibility == 0 && distance(x, source.centroid) > 8 * source.radius) return;
  source_terms(c, x, n, l.source(), true, -1.0, [&](const Node& s, double f, const Moment& m, double d) {
    const bool settled = d > 8 * s.radius && (l.visibility == 0 || l.visibility == 1);
    out.push_back({&s, &l, sent(s, f, m), l.occludable() && !settled});
  });
}

/// The share of a point's indirect light that the terms too weak to cast
/// rays of their own may carry together: such a term takes its link's
/// visibility, which can be wrong by at most the term's whole unoccluded
/// share, so the point's value moves by at most this fraction (in practice
/// far less: a link's rays and the point's mostly agree).
constexpr double kReusedShare = 0.01;

/// The length of the longest prefix of `weak` in its sorted order (by
/// (value, index), ascending) whose terms' values sum to at most `limit` in
/// every channel, with that prefix moved to the front; the rest is left in
/// any order. Quickselect on the prefix's end (Hoare 1961, "Algorithm 65:
/// find"): each step places a pivot with nth_element and keeps the half
/// where the end lies, in linear expected time where a sort took 9 % of the
/// display gather.
std::size_t fitting_prefix(std::vector<std::pair<double, std::size_t>>& weak, std::span<const Term> terms,
                           const RgbD& limit) {
  auto fits = [&](const RgbD& x) { return x.r <= limit.r && x.g <= limit.g && x.b <= limit.b; };
  std::size_t lo = 0, hi = weak.size();  // [0, lo) taken; the end lies in [lo, hi]
  RgbD taken;
  while (lo < hi) {
    const std::size_t mid = lo + (hi - lo) / 2;
    std::nth_element(weak.begin() + std::ptrdiff_t(lo), weak.begin() + std::ptrdiff_t(mid),
                     weak.begin() + std::ptrdiff_t(hi));
    RgbD with = taken;
    for (std::size_t k = lo; k <= mid; ++k) with += terms[weak[k].second].value;
    if (fits(with)) {
      taken = with;
      lo = mid + 1;
    }
    else hi = mid;
  }
  return lo;
}

/// Takes the rays away from the weakest terms (by their unoccluded F B at
/// the point) while together they carry at most kReusedShare of the point's
/// estimated indirect irradiance in every channel (`from_clusters` plus
/// every term at its link's visibility). Most terms of a fine element are
/// weak: on a 1,000-polygon room of boxes this halves the display gather
/// (26.7 -> 14.4 s), and the lit mesh moves by 0.1 % on the mean.
void reuse_weak_visibility(std::vector<Term>& terms, const RgbD& from_clusters) {
  thread_local std::vector<std::pair<double, std::size_t>> weak;
  weak.clear();
  RgbD total = from_clusters;
  for (const Term& t : terms) total += t.value * double(t.link->visibility);
  // A term above this in its largest channel cannot be in the prefix
  // (alone it carries more than the share).
  const double cap = kReusedShare * total.max();
  for (std::size_t i = 0; i < terms.size(); ++i)
    if (terms[i].rays && terms[i].value.max() <= cap) weak.emplace_back(terms[i].value.max(), i);
  const std::size_t reused = fitting_prefix(weak, terms, total * kReusedShare);
  for (std::size_t k = 0; k < reused; ++k) terms[weak[k].second].rays = false;
}

/// The point's shadow rays per casting term, on average, as a fraction of
/// the links' visibility_samples (see rays_for).
constexpr double kRaysPerTerm = 0.5;

/// The rays each term with rays casts: a budget of kRaysPerTerm x samples
/// per such term shared in proportion to each term's unoccluded value, at
/// least one and at most four times samples. The variance of the point's
/// sum is that of the terms' values times their visibility estimates, so
/// rays go where the light is (Shirley, Wang & Zimmerman 1996, "Monte Carlo
/// techniques for direct lighting calculations", choose light sources by
/// their unoccluded contribution): a point among boxes sends half its light
/// through a sixth of its terms, and with half the rays its value is less
/// noisy than with samples rays for every term.
void rays_for(std::span<const Term> terms, int samples, std::vector<int>& rays) {
  double total = 0;
  std::size_t casting = 0;
  for (const Term& t : terms)
    if (t.rays) total += t.value.max(), ++casting;
  const double per_value = total > 0 ? kRaysPerTerm * samples * double(casting) / total : 0.0;
  rays.clear();
  for (const Term& t : terms)
    rays.push_back(t.rays ? int(std::clamp(std::round(t.value.max() * per_value), 1.0, 4.0 * samples)) : 0);
}

/// The sum of the terms' values at x (normal n), each times its visibility:
/// the link's, or the kernel-weighted fraction of the point's own rays to
/// random points of the source (seeded by `id` and the source; rays_for
/// says how many). A point's rays, several hundred on a floor among boxes,
/// are traced together.
RgbD visible_sum(const Context& c, const Vec3& x, const Vec3& n, std::span<const Term> terms, std::uint64_t id,
                 std::vector<double>& fraction) {
  thread_local VisibilityBatch batch;
  thread_local std::vector<int> estimate, rays;
  batch.clear();
  estimate.clear();
  rays_for(terms, c.opt.visibility_samples, rays);
  for (std::size_t i = 0; i < terms.size(); ++i) {
    const Term& t = terms[i];
    if (!t.rays) {
      estimate.push_back(-1);
      continue;
    }
    Rng rng(hash_ids(id, t.source->key, 0x7e47));
    estimate.push_back(batch.add([&](Rng&) { return x; }, n, [&](Rng& r) { return random_point(c, *t.source, r); },
                                 c.normal(*t.source), rays[i], rng));
  }
  batch.trace(c.vis);
  RgbD sum;
  fraction.clear();
  for (std::size_t i = 0; i < terms.size(); ++i) {
    fraction.push_back(estimate[i] >= 0 ? batch.visibility(estimate[i]) : double(terms[i].link->visibility));
    sum += terms[i].value * fraction.back();
  }
  return sum;
}

/// Leaves nearer a display vertex than this many of their radii are taken
/// again by the contact band. Against the path tracer, at 1.5, 2, 3 and 4:
/// box_on_floor's worst foot strip 2.2, 2.3, 1.9 and 1.9 %, the Cornell
/// close-up's worst row 12.3, 7.9, 5.4 and 5.4 % (and its scatter over seeds
/// of the links' rays 6.4-7.9 % at 2, 5.2-5.5 % at 3); at 3,001 box
/// polygons the band takes 2.1 s and 919 MB at 2, 3.3 s and 1,057 MB at 3.
constexpr double kBandRadii = 3;

/// What a display vertex's gather took from the leaves within kBandRadii
/// of their radii (on another polygon: a contact partner, or a corner's):
/// each such source and the fraction of its light that got through, and
/// the gather without them (`base`). The contact band (resolve_contact_band)
/// takes those terms again from the partner's own display mesh. Kept per
/// thread in flat arrays, 8 bytes a term, the source by its index
/// (Node::id): 9,842 box polygons hold 33 million of them.
struct NearSource {
  std::uint32_t source;
  float visibility;
};
struct NearPoint {
  std::uint32_t vertex, count;  // its sources: NearTerms::sources[first, first + count)
  std::size_t first;
  Vec3 x;     // the point gathered at (a millionth of the way into its leaf)
  RgbD base;  // the gathered irradiance less the near sources' share of it
};
struct NearTerms {
  std::vector<NearPoint> points;
  std::vector<NearSource> sources;
};

/// The terms of the gather at x (of the display vertex `vertex`, which
/// gathered `total`) from leaves beside it, into `near`.
void keep_near_terms(const Vec3& x, std::uint32_t vertex, const RgbD& total, std::span<const Term> terms,
                     std::span<const double> fraction, NearTerms& near) {
  NearPoint p{vertex, 0, near.sources.size(), x, total};
  for (std::size_t i = 0; i < terms.size(); ++i) {
    const Node& s = *terms[i].source;
    if (!s.leaf() || !(distance(x, s.centroid) < kBandRadii * s.radius)) continue;
    const float v = float(fraction[i]);
    p.base -= terms[i].value * double(v);
    near.sources.push_back({s.id, v});
    ++p.count;
  }
  if (p.count > 0) near.points.push_back(p);
}

/// Indirect irradiance at the point x (normal nrm) in `leaf`, from the
/// links of the leaf and of its ancestors, with exact point factors. Where
/// a link is partly blocked, the point casts its own rays (seeded by `id`):
/// the element-to-element fraction would carry the shadow of the part of a
/// leaf under a box to the point beside it. Terms from leaves beside the
/// point go to `near` (if given) as the vertex `id`'s.
RgbD gather_point(const Context& c, const Node& leaf, const Vec3& nrm, Vec3 x, std::uint64_t id,
                  NearTerms* near = nullptr) {
  // A millionth of the way into the leaf: at a corner or on an edge of the
  // polygon the factor to each source triangle is a one-sided limit whose
  // direction depends on that triangle, and the limits need not sum to the
  // closure of a room (a furnace corner gets 0.984 instead of 1).
  x = x + (leaf.centroid - x) * 1e-6;
  const RgbD from_clusters = gather_clusters(leaf, x, nrm);
  thread_local std::vector<Term> terms;
  thread_local std::vector<double> fraction;
  terms.clear();
  for (const Node* n = &leaf; n; n = n->parent)
    for (const Link& l : n->links) add_terms(c, x, nrm, l, terms);
  reuse_weak_visibility(terms, from_clusters);
  const RgbD sum = visible_sum(c, x, nrm, terms, id, fraction);
  if (near) keep_near_terms(x, std::uint32_t(id), from_clusters + sum, terms, fraction, *near);
  return from_clusters + sum;
}

/// The display vertices of one leaf: [begin, end) of vertices_by_leaf's
/// order.
struct LeafRun {
  const Node* leaf;
  std::size_t begin, end;
};

/// The display vertices (indices into `at`, their gathering points) in the
/// hierarchy's order of the leaves holding them, and the run of each leaf's
/// vertices in that order (vertices outside every leaf dropped). A leaf's
/// vertices gather through the same links, so taken together their sources
/// stay in cache (1,000 box polygons: the display gather 10.7 -> 9.9 s).
std::vector<LeafRun> vertices_by_leaf(const Context& c, const Hierarchy& h, const Mesh& mesh,
                                      std::span<const Vec3> at, std::vector<std::size_t>& order) {
  std::vector<const Node*> leaf(mesh.vertex_count());
  tbb::parallel_for(std::size_t(0), mesh.vertex_count(), [&](std::size_t v) {
    const int p = mesh.vertex_polygon[v];
    leaf[v] = locate(h, p, at[v], c.scene.polygons[std::size_t(p)].normal);
  });
  std::vector<std::pair<std::uint32_t, std::size_t>> keyed;  // (Node::id: the hierarchy's order, vertex)
  for (std::size_t v = 0; v < leaf.size(); ++v)
    if (leaf[v]) keyed.emplace_back(leaf[v]->id, v);
  std::sort(keyed.begin(), keyed.end());
  order.clear();
  std::vector<LeafRun> runs;
  for (std::size_t i = 0; i < keyed.size(); ++i) {
    if (i == 0 || keyed[i].first != keyed[i - 1].first) runs.push_back({leaf[keyed[i].second], i, i});
    order.push_back(keyed[i].second);
    ++runs.back().end;
  }
  return runs;
}

/// A leaf holding at least this many display vertices first tries to
/// interpolate them from the seven gathers of smooth_samples (on a room of
/// boxes half the display vertices lie in leaves holding more than ten).
constexpr std::size_t kInterpolatedFrom = 8;

/// The largest interpolation error accepted, per channel, as a fraction of
/// the mean of the leaf's corner samples. About the noise of a point's own
/// gather (two gathers at one point with different rays differ by 1 % in
/// the median, 3 % at the 90th percentile), so that interpolated light is
/// no rougher than gathered light: on 1,000 box polygons a third of the
/// vertices are interpolated, and the lit mesh's mean difference from a
/// gather with 16 times the rays goes from 0.647 to 0.663 %.
constexpr double kInterpolationTolerance = 0.02;

/// The leaf's indirect irradiance at its corners and edge midpoints (the
/// nodes of a quadratic element: corner k, then the midpoint of edge k,
/// k + 1), where it is smooth enough to interpolate linearly on the four
/// triangles they make; else nothing. The test is the hierarchical-basis
/// estimate (Bank & Smith 1993, "A posteriori error estimates based on
/// hierarchical bases"): a midpoint's departure from its edge's linear
/// value is four times the fine interpolant's error for a quadratic field;
/// the centroid, gathered too, is compared with the fine interpolant
/// directly, so that a dip inside the leaf that no edge sees still counts.
/// The seven gathers draw the same points on each source (common random
/// numbers): their differences, which the test reads, are then those of
/// the light, not of the rays. Where indirect light is smooth across the
/// leaf (the open floor of a room) its vertices share seven gathers
/// instead of one each: Ward, Rubinstein & Clear's irradiance caching
/// (1988, "A ray tracing solution for diffuse interreflection"), with the
/// leaf's own error estimate in place of their distance heuristic.
std::optional<std::array<RgbD, 6>> smooth_samples(const Context& c, const Node& leaf, const Vec3& nrm) {
  const std::uint64_t seed = hash_ids(leaf.key, 0x1e2f);
  const auto& p = leaf.corner;
  std::array<RgbD, 6> g;
  for (std::size_t k = 0; k < 3; ++k) g[k] = gather_point(c, leaf, nrm, p[k], seed);
  // Relative to the corners' mean: the midpoints and the centre are tested
  // as they come, so that a leaf whose light is not smooth stops early.
  const RgbD scale = (g[0] + g[1] + g[2]) * (kInterpolationTolerance / 3);
  auto within = [&](const RgbD& e) {
    return std::abs(e.r) <= scale.r && std::abs(e.g) <= scale.g && std::abs(e.b) <= scale.b;
  };
  for (std::size_t k = 0; k < 3; ++k) {
    g[k + 3] = gather_point(c, leaf, nrm, (p[k] + p[(k + 1) % 3]) * 0.5, seed);
    if (!within((g[k + 3] - (g[k] + g[(k + 1) % 3]) * 0.5) * 0.25)) return std::nullopt;
  }
  const RgbD centre = gather_point(c, leaf, nrm, leaf.centroid, seed);
  if (!within(centre - (g[3] + g[4] + g[5]) / 3.0)) return std::nullopt;
  return g;
}

/// The linear interpolant on the four triangles of the leaf's corners and
/// edge midpoints (smooth_samples' order) at the barycentric coordinates b,
/// clamped to the leaf: a convex combination of the samples, so never
/// negative.
RgbD interpolate(const std::array<RgbD, 6>& g, std::array<double, 3> b) {
  double sum = 0;
  for (double& x : b) sum += (x = std::clamp(x, 0.0, 1.0));
  if (!(sum > 0)) return g[0];
  for (double& x : b) x /= sum;
  for (std::size_t k = 0; k < 3; ++k) {
    const std::size_t k1 = (k + 1) % 3, k2 = (k + 2) % 3;
    // The corner triangle of k and the midpoints of its two edges.
    if (b[k] >= 0.5) return g[k] * (2 * b[k] - 1) + g[k + 3] * (2 * b[k1]) + g[k2 + 3] * (2 * b[k2]);
  }
  // The middle triangle: the midpoint of edge k, k + 1 faces corner k + 2.
  return g[3] * (1 - 2 * b[2]) + g[4] * (1 - 2 * b[0]) + g[5] * (1 - 2 * b[1]);
}

/// The indirect irradiance of one leaf's display vertices: interpolated
/// where the leaf holds many and the light is smooth across it
/// (smooth_samples), else a gather at each. A leaf holding a vertex of a
/// contact line (a copy on one side of a D0 edge) gathers at each: the
/// light is discontinuous there. Only gathered vertices take part in the
/// contact band: an interpolated leaf passed the smoothness test, so its
/// vertices are within kInterpolationTolerance of their gathers. (Refusing
/// to interpolate leaves beside another polygon's moved no image figure by
/// more than 0.002 points, for 40 % more time at 3,001 box polygons.)
/// Returns the vertices interpolated.
std::size_t gather_leaf(const Context& c, const Mesh& mesh, const LeafRun& run, std::span<const std::size_t> order,
                        std::span<const Vec3> at, std::vector<RgbD>& indirect, NearTerms& near) {
  const Node& leaf = *run.leaf;
  const Vec3& nrm = c.normal(leaf);
  const auto vertices = order.subspan(run.begin, run.end - run.begin);
  const auto on_contact_line = [&] {
    return std::any_of(vertices.begin(), vertices.end(), [&](std::size_t v) { return mesh.side_of(v) != Vec3{}; });
  };
  if (vertices.size() >= kInterpolatedFrom && !on_contact_line())
    if (const auto g = smooth_samples(c, leaf, nrm)) {
      for (std::size_t v : vertices) indirect[v] = interpolate(*g, barycentric(leaf, at[v], nrm));
      return vertices.size();
    }
  for (std::size_t v : vertices) indirect[v] = gather_point(c, leaf, nrm, at[v], v, &near);
  return 0;
}

/// One weight of a display vertex's light on the display mesh's R at
/// another vertex (resolve_contact_band).
struct BandEntry {
  std::uint32_t vertex;
  float weight;
};

/// The weights of one display vertex's row summed by the vertex they weigh
/// as they come (a leaf's pieces read the same few display triangles: a
/// room of 3,001 box polygons held 2 GB of entries unmerged), through a
/// slot per display vertex, so that no sort is needed (sorting the rows
/// was a fifth of the band's time there).
class RowSum {
 public:
  void add(std::uint32_t v, double w) {
    if (v >= slot_.size()) slot_.resize(std::size_t(v) + 1, -1);
    if (slot_[v] < 0) {
      slot_[v] = std::int32_t(row_.size());
      row_.push_back({v, 0.0f});
    }
    row_[std::size_t(slot_[v])].weight += float(w);
  }
  /// The row at its exact size, in the order its vertices first came; the
  /// sum starts again empty.
  std::vector<BandEntry> take() {
    for (const BandEntry& e : row_) slot_[e.vertex] = -1;
    std::vector<BandEntry> out(row_.begin(), row_.end());
    row_.clear();
    return out;
  }

 private:
  std::vector<std::int32_t> slot_;  // per display vertex: its place in row_, or -1
  std::vector<BandEntry> row_;
};

/// What a source leaf s sends the point x (normal n) over the triangle t
/// of it, as weights on the display mesh's R (added to `row`, each times
/// `scale`): t is quartered where x is nearer its centroid than kNearRadii
/// of its radii, `depth` times at most, and each piece sends its exact
/// factor times its R by the three-point rule (by its centroid alone beyond
/// four of its radii, where the kernel is nearly flat over it), each
/// point's R interpolated on the display triangle holding it. Beside a
/// contact line most of what a point receives comes from within its own
/// distance of the line, where the partner's R varies fastest.
void band_stencil(const Context& c, const Vec3& x, const Vec3& n, const Node& s, const Tri& t, int depth,
                  double scale, RowSum& row) {
  const Vec3 centre = (t[0] + t[1] + t[2]) / 3.0;
  double radius = 0;
  for (const Vec3& v : t) radius = std::max(radius, distance(v, centre));
  if (depth > 0 && distance(x, centre) < kNearRadii * radius) {
    const Vec3 a = (t[0] + t[1]) * 0.5, b = (t[1] + t[2]) * 0.5, e = (t[2] + t[0]) * 0.5;
    for (const Tri& q : {Tri{t[0], a, e}, Tri{a, t[1], b}, Tri{e, b, t[2]}, Tri{a, b, e}})
      band_stencil(c, x, n, s, q, depth - 1, scale, row);
    return;
  }
  const double f = point_front_form_factor(x, n, t, c.normal(s));
  if (!(f > 0)) return;
  const bool far = distance(x, centre) > 4 * radius;
  const std::array<Vec3, 3> points = far ? std::array<Vec3, 3>{centre} : rule_points(t);
  const std::size_t count = far ? 1 : 3;
  for (std::size_t i = 0; i < count; ++i) {
    const MeshField::Stencil st = c.direct.stencil(s.polygon, points[i]);
    for (std::size_t k = 0; k < 3; ++k)
      if (st.w[k] > 0) row.add(st.v[k], scale * f / double(count) * st.w[k]);
  }
}

/// The quarterings of a near source leaf (band_stencil), where the point is
/// near the piece. One does best against the path tracer: box_on_floor's
/// worst foot strip 6.9, 2.3, 4.0, 4.4 and 4.5 % at 0, 1, 2, 3 and 4 levels,
/// the Cornell close-up's worst row 9.1, 7.9, 7.9 % at 0, 1 and 2, the three
/// 256 x 256 images' worst blocks the same or better at 1 than at 2 (their
/// mean error to the fifth digit); each level costs four times the last.
constexpr int kNearDepth = 1;

/// Jacobi passes of the contact band: on both sides of a contact line each
/// point's light comes mostly from the other side's, a coupling of about
/// rho^2 / 4 a pass, so three passes leave (rho^2 / 4)^3 of the first
/// change: 2e-4 at rho 0.5, 3e-3 at 0.75.
constexpr int kBandPasses = 3;

/// The contact band: the display vertices whose gather took a leaf beside
/// them (the points of `parts`) take those terms again from the display mesh's
/// R = rho (direct + indirect) over each such leaf, in Jacobi passes from
/// the gathered values: each vertex's value is then its gather with those
/// terms replaced by a linear function of the mesh's R (band_stencil),
/// built once. A leaf's mean is brighter than its partner's limit at a
/// contact line (where each side sees mostly the other's dark foot): a
/// close-up of the Cornell box's short block had its rows along the line
/// 14-21 % too bright against the path tracer, 7 % with the band. The
/// display mesh is graded toward every concave junction where light is
/// interreflected (MeshingOptions::interreflection), so the partner's mesh
/// resolves its light there; the cost grows with the vertices beside them.
void resolve_contact_band(const Context& c, const Hierarchy& h, const Mesh& mesh, const std::vector<RgbD>& direct,
                          const std::vector<NearTerms*>& parts, std::vector<RgbD>& indirect) {
  std::vector<std::pair<const NearTerms*, const NearPoint*>> points;  // each vertex once, in any order
  std::size_t terms = 0;
  for (const NearTerms* part : parts) {
    for (const NearPoint& p : part->points) points.emplace_back(part, &p);
    terms += part->sources.size();
  }
  if (points.empty()) return;
  const std::size_t runs = points.size();
  std::vector<std::vector<BandEntry>> rows(runs);
  Progress progress("hierarchical contact band", runs);
  tbb::parallel_for(std::size_t(0), runs, [&](std::size_t r) {
    const auto& [part, p] = points[r];
    const Vec3& nrm = c.scene.polygons[std::size_t(mesh.vertex_polygon[p->vertex])].normal;
    thread_local RowSum row;
    for (std::size_t i = p->first; i < p->first + p->count; ++i) {
      const NearSource& t = part->sources[i];
      const Node& source = *h.all[t.source];
      band_stencil(c, p->x, nrm, source, source.corner, kNearDepth, double(t.visibility), row);
    }
    rows[r] = row.take();
    progress.advance();
  });
  progress.done();
  for (NearTerms* part : parts) std::vector<NearSource>().swap(part->sources);  // the rows hold them now
  std::size_t entries = 0;
  for (const auto& row : rows) entries += row.size();
  log_debug("contact band: {} display vertices, {} terms from leaves beside them, {} weights", runs, terms,
            entries);
  std::vector<RgbD> rho(mesh.vertex_count()), reflected(mesh.vertex_count());
  for (std::size_t v = 0; v < rho.size(); ++v) rho[v] = to_double(c.scene.material_of(mesh.vertex_polygon[v]).reflectance);
  for (int pass = 0; pass < kBandPasses; ++pass) {
    for (std::size_t v = 0; v < reflected.size(); ++v) reflected[v] = rho[v] * (direct[v] + indirect[v]);
    tbb::parallel_for(std::size_t(0), runs, [&](std::size_t r) {
      RgbD value = points[r].second->base;
      for (const BandEntry& e : rows[r]) value += reflected[e.vertex] * double(e.weight);
      for (int ch = 0; ch < 3; ++ch) value[ch] = std::max(0.0, value[ch]);
      indirect[points[r].second->vertex] = value;
    });
  }
}

/// The indirect irradiance of every display vertex (the display mesh is
/// graded toward contact lines, where it varies fastest), leaf by leaf
/// (gather_leaf), then the contact band's. Each gathered value depends on
/// its leaf and vertex alone and the band's on the gathered values, not on
/// the order or the threads.
std::vector<RgbD> display_gather(const Context& c, const Hierarchy& h, const Mesh& mesh,
                                 const std::vector<RgbD>& direct, SolveResult& out) {
  std::vector<RgbD> indirect(mesh.vertex_count());
  std::vector<Vec3> at(mesh.vertex_count());
  const double side_offset = SceneTolerances::of(c.scene).side_offset;
  for (std::size_t v = 0; v < at.size(); ++v) at[v] = mesh.positions[v] + mesh.side_of(v) * side_offset;
  std::vector<std::size_t> order;
  const std::vector<LeafRun> runs = vertices_by_leaf(c, h, mesh, at, order);
  Progress progress("hierarchical display gather", order.size());
  std::atomic<std::size_t> interpolated{0};
  tbb::enumerable_thread_specific<NearTerms> near;
  tbb::parallel_for(std::size_t(0), runs.size(), [&](std::size_t i) {
    interpolated.fetch_add(gather_leaf(c, mesh, runs[i], order, at, indirect, near.local()), std::memory_order_relaxed);
    progress.advance(runs[i].end - runs[i].begin);
  });
  progress.done();
  out.interpolated_vertices = interpolated.load();
  std::vector<NearTerms*> parts;
  for (NearTerms& part : near) parts.push_back(&part);
  // A count of bounces asked is kept exactly: the band's passes would add
  // bounces to the terms they take again.
  if (c.opt.bounces < 0) resolve_contact_band(c, h, mesh, direct, parts, indirect);
  return indirect;
}

/// B = E + rho (H_direct + H_indirect) at every display vertex, the indirect
/// part averaged across seams between coplanar polygons.
void write_radiosity(const Scene& scene, Mesh& mesh, const std::vector<RgbD>& direct, std::vector<RgbD>& indirect) {
  average_indirect_across_seams(scene, mesh, indirect);
  mesh.radiosity.assign(mesh.vertex_count(), Rgb{});
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v) {
    const Material& m = scene.material_of(mesh.vertex_polygon[v]);
    const RgbD b = m.emitted_radiosity() + to_double(m.reflectance) * (direct[v] + indirect[v]);
    if (!b.finite()) throw RunError(fmt::format("non-finite radiosity at vertex {}", v));
    mesh.radiosity[v] = to_float(b);
  }
}

/// The leaves' flattened links serve the sweeps and the energy account
/// alone: freed before the display gather, whose vertices gather through
/// the links themselves (9,842 box polygons: 600 MB).
void release_leaf_links(Hierarchy& h) {
  tbb::parallel_for(std::size_t(0), h.leaves.size(), [&](std::size_t i) {
    std::vector<FlatLink>().swap(h.leaves[i]->flat);
    std::vector<SlopedLink>().swap(h.leaves[i]->sloped);
  });
}

/// Energy: what the leaves absorb; what escapes is the direct light that
/// lands nowhere plus the reflected power that no link carries. The
/// vertices' gather is one more bounce than the sweeps ran: it is gathered
/// on the elements too, so that the account matches.
void account_energy(const Context& c, Hierarchy& h, SolveResult& out) {
  if (h.all.empty()) h.collect();
  gather(c, h);
  RgbD landed, leaving, arriving;
  for (Node* n : h.all) {
    out.links += n->links.size() + n->cluster_links.size();
    out.cluster_links += n->cluster_links.size();
  }
  out.clusters = h.clusters.size();
  for (Node* n : h.leaves) {
    ++out.elements;
    arriving += n->indirect * n->area;
    out.absorbed += (RgbD(1.0) - n->rho) * (n->direct + n->indirect) * n->area;
    landed += n->direct * n->area;
    leaving += n->reflected * n->area;
  }
  auto positive = [](const RgbD& x) { return RgbD(std::max(0.0, x.r), std::max(0.0, x.g), std::max(0.0, x.b)); };
  out.escaped = positive(out.emitted - landed) + positive(leaving - arriving);
}

}  // namespace

SolveResult solve_hierarchical(const Scene& scene, Mesh& mesh, const Visibility& vis,
                               const PairTable& pairs, const std::vector<RgbD>& direct_vertex,
                               const SolverOptions& opt) {
  const std::uint64_t rays0 = vis.rays_cast();
  const MeshField field(scene, mesh, direct_vertex);
  Context c{scene, vis, pairs, field, opt};
  SolveResult out;
  out.method = opt.bounces >= 0 ? "hierarchical-jacobi" : "hierarchical";
  Hierarchy h;
  make_roots(scene, h);
  const double power = emitted_power(scene, out);
  set_tolerances(c, power);
  tbb::parallel_for(std::size_t(0), h.roots.size(), [&](std::size_t r) { init_node(c, *h.roots[r]); });
  std::vector<Node*> roots;
  for (auto& r : h.roots) roots.push_back(r.get());
  if (!roots.empty()) build_clusters(c, h, roots);

  double residual = 0;
  const int rounds = opt.bounces == 0 ? 0 : std::max(1, opt.refine_rounds);
  for (int round = 0; round < rounds; ++round) {
    c.round = round;
    link(c, h);
    Timer t;
    const int sweeps = sweep(c, h, opt.bounces, opt.tolerance * std::max(power, 1e-300), residual);
    out.iterations += sweeps;
    log_info("hierarchical round {} of {}: {} leaves, {} sweeps in {:.2f} s, change {:.3g} of the emitted power",
             round + 1, rounds, h.leaves.size(), sweeps, t.seconds(), power > 0 ? residual / power : 0.0);
  }
  out.residual = power > 0 && rounds > 0 ? residual / power : 0.0;

  account_energy(c, h, out);
  release_leaf_links(h);
  std::vector<RgbD> indirect =
      rounds > 0 ? display_gather(c, h, mesh, direct_vertex, out) : std::vector<RgbD>(mesh.vertex_count());
  write_radiosity(scene, mesh, direct_vertex, indirect);
  out.nodes = c.nodes.load();
  out.rays = vis.rays_cast() - rays0;
  return out;
}

}  // namespace penumbra
