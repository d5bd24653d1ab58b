#include "render/path_tracer.h"

#include <algorithm>
#include <cmath>

#include "render/renderer.h"
#include "scene/scene.h"
#include "util/random.h"

namespace penumbra {
namespace {

/// Lights as a list of triangles, chosen in proportion to emitted power.
struct LightSampler {
  struct Tri {
    Vec3 a, b, c, n;
    double area;
    RgbD radiance;
  };
  std::vector<Tri> tris;
  std::vector<double> cdf;

  explicit LightSampler(const Scene& scene) {
    double total = 0;
    for (int l : scene.lights) {
      const auto& p = scene.polygons[std::size_t(l)];
      const RgbD le = to_double(scene.material_of(l).emission);
      for (const auto& t : triangulate_polygon(p.vertices)) {
        Tri tri{p.vertices[std::size_t(t[0])], p.vertices[std::size_t(t[1])],
                p.vertices[std::size_t(t[2])], p.normal, 0, le};
        tri.area = 0.5 * length(cross(tri.b - tri.a, tri.c - tri.a));
        if (!(tri.area > 0)) continue;
        tris.push_back(tri);
        total += tri.area * le.mean();
        cdf.push_back(total);
      }
    }
    for (double& c : cdf) c /= total;
  }
  /// Picks a triangle; returns its index and the probability of the pick.
  std::size_t pick(double u, double& prob) const {
    const auto it = std::lower_bound(cdf.begin(), cdf.end(), u);
    const std::size_t k = std::min<std::size_t>(std::size_t(it - cdf.begin()), cdf.size() - 1);
    prob = cdf[k] - (k ? cdf[k - 1] : 0.0);
    return k;
  }
};

Vec3 cosine_direction(const Vec3& n, double u1, double u2) {
  return cosine_direction(Frame::from_normal({}, n), u1, u2);
}

class Tracer {
 public:
  Tracer(const Scene& s, const Visibility& v, const PathTracerOptions& o)
      : scene_(s), vis_(v), opt_(o), lights_(s) {}

  RgbD radiance(Ray ray, Rng& rng) const {
    RgbD sum, throughput(1.0);
    for (int depth = 0; depth < opt_.max_depth; ++depth) {
      const Hit h = vis_.intersect(ray);
      if (!h.hit) break;
      const auto& poly = scene_.polygons[std::size_t(h.id)];
      if (dot(poly.normal, ray.direction) >= 0) break;  // back side: absorbs, emits nothing
      const Material& m = scene_.material_of(h.id);
      // Emission is counted on camera rays only; later bounces get it by NEE.
      if (depth == 0) sum += throughput * to_double(m.emission);
      const Vec3 x = ray.origin + ray.direction * h.t;
      const RgbD rho = to_double(m.reflectance);
      if (rho.is_black()) break;
      sum += throughput * rho * next_event(x, poly.normal, rng);
      throughput = throughput * rho;  // cosine sampling: f cos / pdf = rho
      if (depth + 1 >= opt_.roulette_depth) {
        const double q = std::min(0.95, throughput.max());
        if (rng.uniform() >= q) break;
        throughput = throughput / q;
      }
      ray.origin = x + poly.normal * vis_.epsilon();
      ray.direction = cosine_direction(poly.normal, rng.uniform(), rng.uniform());
      ray.tnear = vis_.epsilon();
      ray.tfar = HUGE_VAL;
    }
    return sum;
  }

 private:
  /// Direct radiance reflected at x per unit reflectance: L_e G V / (pi pdf).
  RgbD next_event(const Vec3& x, const Vec3& n, Rng& rng) const {
    if (lights_.tris.empty()) return {};
    double prob;
    const auto& t = lights_.tris[lights_.pick(rng.uniform(), prob)];
    double u = rng.uniform(), v = rng.uniform();
    if (u + v > 1) { u = 1 - u; v = 1 - v; }
    const Vec3 y = t.a + (t.b - t.a) * u + (t.c - t.a) * v;
    const Vec3 d = y - x;
    const double r2 = length2(d);
    if (!(r2 > 0)) return {};
    const double cos_x = dot(n, d), cos_y = -dot(t.n, d);
    if (cos_x <= 0 || cos_y <= 0) return {};
    if (vis_.occluded(x, y)) return {};
    const double g = cos_x * cos_y / (r2 * r2);
    return t.radiance * (g * t.area / (kPi * prob));
  }

  const Scene& scene_;
  const Visibility& vis_;
  const PathTracerOptions& opt_;
  LightSampler lights_;
};

}  // namespace

struct PathTracer::Impl {
  PathTracerOptions options;
  Tracer tracer;
  Impl(const Scene& s, const Visibility& v, const PathTracerOptions& o) : options(o), tracer(s, v, options) {}
};

PathTracer::PathTracer(const Scene& scene, const Visibility& bvh, const PathTracerOptions& options)
    : impl_(std::make_unique<Impl>(scene, bvh, options)) {}
PathTracer::~PathTracer() = default;

RgbD PathTracer::radiance(const Ray& ray, Rng& rng) const { return impl_->tracer.radiance(ray, rng); }

Image path_trace(const Scene& scene, const Visibility& bvh, const PinholeCamera& cam,
                 const PathTracerOptions& opt) {
  const PathTracer tracer(scene, bvh, opt);
  return render_pixels(cam, opt.spp, opt.seed, "path trace",
                       [&](const Ray& r, Rng& rng) { return tracer.radiance(r, rng); });
}

}  // namespace penumbra
