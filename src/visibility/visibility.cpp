// The Embree 3 backend: the only translation unit that includes Embree.
#include "visibility/visibility.h"

#include <embree3/rtcore.h>
#include <pmmintrin.h>
#include <xmmintrin.h>

#include <cfloat>
#include <limits>

#include <tbb/blocked_range.h>
#include <tbb/task_arena.h>
#include <tbb/parallel_for.h>

#include "geometry/mesh.h"
#include "geometry/polygon.h"
#include "scene/scene.h"
#include "util/error.h"
#include "util/log.h"

namespace penumbra {
namespace {

void embree_error(void*, RTCError code, const char* message) {
  log_message(LogLevel::error, fmt::format("embree error {}: {}", int(code), message ? message : ""));
}

/// Embree asks for flush-to-zero and denormals-are-zero in every thread that
/// traces rays; setting them is cheap and idempotent.
inline void set_ftz_daz() {
  _MM_SET_FLUSH_ZERO_MODE(_MM_FLUSH_ZERO_ON);
  _MM_SET_DENORMALS_ZERO_MODE(_MM_DENORMALS_ZERO_ON);
}

}  // namespace

struct Visibility::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::vector<int> ids;
  std::vector<Vec3> normals;  // unit normal of each triangle, in double
  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }
};

Visibility::Visibility(std::span<const Vec3> positions, std::span<const std::array<int, 3>> triangles,
                       std::span<const int> ids)
    : impl_(std::make_unique<Impl>()), triangle_count_(triangles.size()) {
  set_ftz_daz();
  impl_->device = rtcNewDevice(nullptr);
  if (!impl_->device) throw RunError("embree: cannot create a device");
  rtcSetDeviceErrorFunction(impl_->device, embree_error, nullptr);
  impl_->scene = rtcNewScene(impl_->device);
  // ROBUST: no cracks between triangles that share an edge, at a small cost.
  rtcSetSceneFlags(impl_->scene, RTC_SCENE_FLAG_ROBUST);
  rtcSetSceneBuildQuality(impl_->scene, RTC_BUILD_QUALITY_HIGH);
  impl_->ids.assign(ids.begin(), ids.end());

  Bounds3 box;
  for (const Vec3& p : positions) box.extend(p);
  // Embree gets the geometry rebased on the centre of its bounds (the
  // offset stays in double here), so float holds it to 2^-24 of the scene's
  // own size wherever the scene lies: a room translated by 1e7 keeps its
  // millimetres.
  origin_ = box.empty() ? Vec3{} : (box.lo + box.hi) * 0.5;
  // Error bound of a query end: each float coordinate is off by up to half an
  // ulp of the largest rebased coordinate (2^-24 of half the diagonal), and
  // Embree's watertight test adds a few ulps of its own. 2^-17 of the
  // diagonal (128 float ulps) covers both with margin, below 1e-5 of the scene.
  epsilon_ = length(box.diagonal()) * 0x1p-17;
  if (!(epsilon_ > 0)) epsilon_ = DBL_MIN;

  if (!triangles.empty()) {
    RTCGeometry geom = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(
        geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), positions.size()));
    for (std::size_t i = 0; i < positions.size(); ++i) {
      const Vec3 p = positions[i] - origin_;
      v[3 * i + 0] = float(p.x);
      v[3 * i + 1] = float(p.y);
      v[3 * i + 2] = float(p.z);
    }
    auto* idx = static_cast<unsigned*>(rtcSetNewGeometryBuffer(
        geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), triangles.size()));
    impl_->normals.resize(triangles.size());
    for (std::size_t t = 0; t < triangles.size(); ++t) {
      for (int k = 0; k < 3; ++k) idx[3 * t + std::size_t(k)] = unsigned(triangles[t][std::size_t(k)]);
      const Vec3& a = positions[std::size_t(triangles[t][0])];
      impl_->normals[t] = normalize(cross(positions[std::size_t(triangles[t][1])] - a,
                                          positions[std::size_t(triangles[t][2])] - a));
    }
    rtcCommitGeometry(geom);
    rtcAttachGeometry(impl_->scene, geom);
    rtcReleaseGeometry(geom);
  }
  rtcCommitScene(impl_->scene);
}

Visibility::~Visibility() = default;

void Visibility::count_rays(std::size_t n) const {
  const int slot = tbb::this_task_arena::current_thread_index();
  rays_[std::size_t(slot < 0 ? 0 : slot) % kCounters].n.fetch_add(n, std::memory_order_relaxed);
}

std::uint64_t Visibility::rays_cast() const {
  std::uint64_t total = 0;
  for (const Counter& c : rays_) total += c.n.load(std::memory_order_relaxed);
  return total;
}

namespace {

/// The Embree ray of the open segment a-b, relative to `origin`; false when
/// the segment is no longer than twice the error bound (both ends on the same
/// surface point: nothing can lie between them). The direction is left
/// unnormalised, so t runs from 0 at a to 1 at b, and both ends move in by
/// the bound so the surfaces a and b lie on never count as blockers.
bool segment_ray(const Vec3& a, const Vec3& b, const Vec3& origin, double epsilon, RTCRay& ray) {
  const Vec3 d = b - a;
  const double len = length(d);
  if (!(len > 2 * epsilon)) return false;
  ray = RTCRay{};
  const Vec3 o = a - origin;
  ray.org_x = float(o.x);
  ray.org_y = float(o.y);
  ray.org_z = float(o.z);
  ray.dir_x = float(d.x);
  ray.dir_y = float(d.y);
  ray.dir_z = float(d.z);
  ray.tnear = float(epsilon / len);
  ray.tfar = float(1.0 - epsilon / len);
  ray.mask = 0xFFFFFFFFu;
  return true;
}

/// Fewer rays than this are traced one by one, more as one stream.
constexpr std::size_t kStreamFrom = 16;

/// Embree marks an occluded ray by setting its tfar to -inf.
bool blocked(const RTCRay& ray) { return ray.tfar == -std::numeric_limits<float>::infinity(); }

}  // namespace

bool Visibility::occluded(const Vec3& a, const Vec3& b) const {
  RTCRay ray;
  if (!segment_ray(a, b, origin_, epsilon_, ray)) return false;
  count_rays(1);
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  rtcOccluded1(impl_->scene, &context, &ray);
  return blocked(ray);
}

void Visibility::occluded_here(std::span<const Segment> segments, std::span<std::uint8_t> out) const {
  if (out.size() < segments.size()) throw RunError("Visibility::occluded_here: output too small");
  thread_local std::vector<RTCRay> rays;
  thread_local std::vector<std::size_t> index;
  rays.clear();
  index.clear();
  for (std::size_t k = 0; k < segments.size(); ++k) {
    out[k] = 0;
    RTCRay ray;
    if (!segment_ray(segments[k].a, segments[k].b, origin_, epsilon_, ray)) continue;
    rays.push_back(ray);
    index.push_back(k);
  }
  if (rays.empty()) return;
  count_rays(rays.size());
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  // A stream pays for itself from a few dozen rays: the four of one link's
  // estimate traced as a stream took the display gather 14.3 -> 16.2 s.
  if (rays.size() < kStreamFrom) {
    for (RTCRay& ray : rays) rtcOccluded1(impl_->scene, &context, &ray);
  } else {
    context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    rtcOccluded1M(impl_->scene, &context, rays.data(), unsigned(rays.size()), sizeof(RTCRay));
  }
  for (std::size_t i = 0; i < rays.size(); ++i) out[index[i]] = blocked(rays[i]) ? 1 : 0;
}

void Visibility::occluded(std::span<const Segment> segments, std::span<std::uint8_t> out) const {
  if (out.size() < segments.size()) throw RunError("Visibility::occluded: output too small");
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, segments.size(), 256),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      set_ftz_daz();
                      occluded_here(segments.subspan(r.begin(), r.size()), out.subspan(r.begin(), r.size()));
                    });
}

Hit Visibility::intersect(const Ray& r) const {
  count_rays(1);
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRayHit rh{};
  const Vec3 o = r.origin - origin_;
  rh.ray.org_x = float(o.x);
  rh.ray.org_y = float(o.y);
  rh.ray.org_z = float(o.z);
  rh.ray.dir_x = float(r.direction.x);
  rh.ray.dir_y = float(r.direction.y);
  rh.ray.dir_z = float(r.direction.z);
  rh.ray.tnear = float(r.tnear);
  rh.ray.tfar = r.tfar >= double(FLT_MAX) ? FLT_MAX : float(r.tfar);
  rh.ray.mask = 0xFFFFFFFFu;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(impl_->scene, &context, &rh);
  Hit h;
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return h;
  h.hit = true;
  h.t = rh.ray.tfar;
  h.triangle = int(rh.hit.primID);
  h.id = impl_->ids.empty() ? h.triangle : impl_->ids[rh.hit.primID];
  h.u = rh.hit.u;
  h.v = rh.hit.v;
  h.geometric_normal = impl_->normals[rh.hit.primID];
  return h;
}

std::unique_ptr<Visibility> build_scene_visibility(const Scene& scene) {
  std::vector<Vec3> positions;
  std::vector<std::array<int, 3>> triangles;
  std::vector<int> ids;
  for (std::size_t p = 0; p < scene.polygons.size(); ++p) {
    const auto& poly = scene.polygons[p];
    const int base = int(positions.size());
    positions.insert(positions.end(), poly.vertices.begin(), poly.vertices.end());
    for (const auto& t : triangulate_polygon(poly.vertices)) {
      triangles.push_back({base + t[0], base + t[1], base + t[2]});
      ids.push_back(int(p));
    }
  }
  return std::make_unique<Visibility>(positions, triangles, ids);
}

std::unique_ptr<Visibility> build_mesh_visibility(const Mesh& mesh) {
  std::vector<int> ids(mesh.triangles.size());
  for (std::size_t i = 0; i < ids.size(); ++i) ids[i] = int(i);
  return std::make_unique<Visibility>(mesh.positions, mesh.triangles, ids);
}

}  // namespace penumbra
