#include "visibility/shaft.h"

#include <algorithm>

#include <tbb/parallel_for.h>

#include "scene/scene.h"

namespace penumbra {

bool Shaft::excludes(const Bounds3& b, double tol) const {
  if (!box.overlaps(b)) return true;
  for (const Plane& p : planes) {
    // The box corner farthest along the plane normal.
    const Vec3 c{p.normal.x >= 0 ? b.hi.x : b.lo.x, p.normal.y >= 0 ? b.hi.y : b.lo.y,
                 p.normal.z >= 0 ? b.hi.z : b.lo.z};
    if (p.signed_distance(c) <= tol) return true;
  }
  return false;
}

bool Shaft::excludes(std::span<const Vec3> poly, double tol) const {
  for (const Plane& p : planes) {
    bool all_out = true;
    for (const Vec3& v : poly) all_out = all_out && p.signed_distance(v) <= tol;
    if (all_out) return true;
  }
  return false;
}

Shaft make_shaft(std::span<const Vec3> a, std::span<const Vec3> b, double tol) {
  std::vector<Vec3> pts(a.begin(), a.end());
  pts.insert(pts.end(), b.begin(), b.end());
  Shaft s;
  for (const Vec3& p : pts) s.box.extend(p);
  if (pts.size() > 24) return s;  // large n-gons: the box alone (conservative)
  // Brute-force hull planes: a plane through three points that has every
  // point on one side (within tol) is a face plane of the hull.
  const std::size_t n = pts.size();
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = i + 1; j < n; ++j)
      for (std::size_t k = j + 1; k < n; ++k) {
        const Vec3 nrm = cross(pts[j] - pts[i], pts[k] - pts[i]);
        const double len = length(nrm);
        if (!(len > tol * tol)) continue;
        Plane pl = Plane::through(pts[i], nrm / len);
        bool pos = true, neg = true;
        for (const Vec3& q : pts) {
          const double d = pl.signed_distance(q);
          pos = pos && d >= -tol;
          neg = neg && d <= tol;
        }
        if (neg && !pos) pl = {-pl.normal, -pl.offset};
        if (!pos && !neg) continue;
        s.planes.push_back(pl);
      }
  return s;
}

bool pair_faces_away(const Scene& scene, int source, int receiver, double tol) {
  const auto& s = scene.polygons[std::size_t(source)];
  const auto& r = scene.polygons[std::size_t(receiver)];
  if (source == receiver) return true;
  const auto all_behind = [&](const ScenePolygon& p, const Plane& pl) {
    return std::all_of(p.vertices.begin(), p.vertices.end(),
                       [&](const Vec3& v) { return pl.signed_distance(v) <= tol; });
  };
  return all_behind(r, s.plane) || all_behind(s, r.plane);
}

BoxTree polygon_box_tree(const Scene& scene) {
  std::vector<Bounds3> boxes;
  boxes.reserve(scene.polygons.size());
  for (const ScenePolygon& p : scene.polygons) boxes.push_back(p.bounds);
  return BoxTree(boxes);
}

PairClass classify_pair(const Scene& scene, const BoxTree& polygons, int source, int receiver,
                        std::vector<int>* occluders) {
  const double tol = SceneTolerances::of(scene).length;
  if (pair_faces_away(scene, source, receiver, tol)) return PairClass::culled;
  const auto& s = scene.polygons[std::size_t(source)];
  const auto& r = scene.polygons[std::size_t(receiver)];
  // Only the parts in front of both planes exchange light: clip each polygon
  // by the other's plane before building the shaft.
  const auto rc = clip_polygon(r.vertices, s.plane, tol);
  const auto sc = clip_polygon(s.vertices, r.plane, tol);
  if (rc.size() < 3 || sc.size() < 3) return PairClass::culled;
  Shaft shaft = make_shaft(sc, rc, tol);
  shaft.planes.push_back(s.plane);  // blockers must reach in front of both planes
  shaft.planes.push_back(r.plane);
  bool any = false;
  polygons.query([&](const Bounds3& b) { return !shaft.excludes(b, tol); },
                 [&](int o) {
                   if (o == source || o == receiver || shaft.excludes(scene.polygons[std::size_t(o)].vertices, tol))
                     return true;
                   any = true;
                   if (occluders) occluders->push_back(o);
                   return occluders != nullptr;  // the first one settles the class
                 });
  if (occluders) std::sort(occluders->begin(), occluders->end());
  return any ? PairClass::partial : PairClass::unoccluded;
}

PairClass classify_pair(const Scene& scene, int source, int receiver, std::vector<int>* occluders) {
  return classify_pair(scene, polygon_box_tree(scene), source, receiver, occluders);
}

PairTable::PairTable(const Scene& scene, std::size_t max_polygons)
    : scene_(&scene),
      tree_(polygon_box_tree(scene)),
      n_(scene.polygons.size()),
      full_(scene.polygons.size() <= max_polygons) {
  light_row_.assign(n_, -1);
  std::vector<int> sources;
  if (full_) {
    for (std::size_t i = 0; i < n_; ++i) sources.push_back(int(i));
  } else {
    sources = scene.lights;
  }
  for (std::size_t k = 0; k < sources.size(); ++k) light_row_[std::size_t(sources[k])] = int(k);
  table_.resize(sources.size() * n_);
  occluders_.resize(sources.size() * n_);
  tbb::parallel_for(std::size_t(0), sources.size(), [&](std::size_t k) {
    for (std::size_t r = 0; r < n_; ++r)
      table_[k * n_ + r] = classify_pair(scene, tree_, sources[k], int(r), &occluders_[k * n_ + r]);
  });
}

PairClass PairTable::operator()(int source, int receiver) const {
  const int row = light_row_[std::size_t(source)];
  if (row >= 0) return table_[std::size_t(row) * n_ + std::size_t(receiver)];
  const double tol = SceneTolerances::of(*scene_).length;
  return pair_faces_away(*scene_, source, receiver, tol) ? PairClass::culled : PairClass::partial;
}

const std::vector<int>* PairTable::occluders(int source, int receiver) const {
  const int row = light_row_[std::size_t(source)];
  if (row < 0) return nullptr;
  return &occluders_[std::size_t(row) * n_ + std::size_t(receiver)];
}

bool PairTable::capsule_may_block(int source, int receiver, const Vec3& a, const Vec3& b, double radius) const {
  const Vec3 d = b - a;
  const auto* occluders = source >= 0 ? this->occluders(source, receiver) : nullptr;
  if (occluders) {
    for (int o : *occluders)
      if (segment_meets_box(a, d, scene_->polygons[std::size_t(o)].bounds, radius)) return true;
    return false;
  }
  bool any = false;
  tree_.query([&](const Bounds3& box) { return segment_meets_box(a, d, box, radius); },
              [&](int o) {
                any = o != source && o != receiver;
                return !any;
              });
  return any;
}

std::vector<int> PairTable::occluders_seen_from(int light, int receiver, const Vec3& p) const {
  const std::vector<int>* listed = occluders(light, receiver);
  if (!listed || listed->empty()) return {};
  const double tol = SceneTolerances::of(*scene_).length;
  const auto& lv = scene_->polygons[std::size_t(light)].vertices;
  std::vector<Vec3> hull(lv.begin(), lv.end());
  hull.push_back(p);
  const Shaft shaft = make_shaft(hull, {}, tol);
  std::vector<int> out;
  auto seen = [&](int o) {
    if (std::binary_search(listed->begin(), listed->end(), o)) out.push_back(o);
    return true;
  };
  tree_.query([&](const Bounds3& box) { return !shaft.excludes(box, tol); }, seen);
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<bool> PairTable::polygons_in_partial_pairs() const {
  std::vector<bool> out(n_, !full_);
  if (!full_) return out;
  for (std::size_t a = 0; a < n_; ++a)
    for (std::size_t b = 0; b < n_; ++b)
      if (a != b && table_[a * n_ + b] == PairClass::partial) out[a] = out[b] = true;
  return out;
}

PairTable::Counts PairTable::light_pair_counts() const {
  Counts c;
  for (int l : scene_->lights)
    for (std::size_t r = 0; r < n_; ++r) {
      if (int(r) == l) continue;
      ++c.total;
      switch ((*this)(l, int(r))) {
        case PairClass::culled: ++c.culled; break;
        case PairClass::unoccluded: ++c.unoccluded; break;
        case PairClass::partial: ++c.partial; break;
      }
    }
  return c;
}

}  // namespace penumbra
