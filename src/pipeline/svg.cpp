// One receiver's discontinuity mesh as SVG: the first thing to look at when a
// shadow looks wrong. Triangles in grey, shadow boundaries coloured by kind.
#include <algorithm>
#include <sstream>

#include <fmt/format.h>

#include "io/atomic_file.h"
#include "pipeline/pipeline.h"
#include "util/error.h"

namespace penumbra {
namespace {

const char* kind_colour(std::uint8_t kind) {
  return kind == 0 ? "#d62728" : kind == 1 ? "#1f77b4" : "#2ca02c";  // D0 red, D1 blue, D2 green
}

}  // namespace

void write_receiver_svg(const std::string& path, const LitScene& lit, int polygon) {
  const Scene& s = lit.scene;
  if (polygon < 0 || std::size_t(polygon) >= s.polygons.size())
    throw InputError(s.path, 0, fmt::format("no polygon {} (the scene has {})", polygon, s.polygons.size()));
  const auto& poly = s.polygons[std::size_t(polygon)];
  const Frame fr = Frame::from_polygon(poly.vertices);
  Vec2 lo{HUGE_VAL, HUGE_VAL}, hi{-HUGE_VAL, -HUGE_VAL};
  for (const Vec3& v : poly.vertices) {
    const Vec2 q = fr.to_local(v);
    lo = {std::min(lo.x, q.x), std::min(lo.y, q.y)};
    hi = {std::max(hi.x, q.x), std::max(hi.y, q.y)};
  }
  const double size = std::max(hi.x - lo.x, hi.y - lo.y);
  const double scale = 1000.0 / size, w = (hi.x - lo.x) * scale + 40, h = (hi.y - lo.y) * scale + 40;
  // SVG's y runs down: flip so the drawing reads like the polygon seen from its front.
  const auto xy = [&](const Vec3& p) {
    const Vec2 q = fr.to_local(p);
    return Vec2{(q.x - lo.x) * scale + 20, (hi.y - q.y) * scale + 20};
  };
  const auto pt = [&](const Vec3& p) {
    const Vec2 q = xy(p);
    return fmt::format("{:.3f},{:.3f}", q.x, q.y);
  };
  std::ostringstream svg;
  svg << fmt::format("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{:.0f}\" height=\"{:.0f}\">\n", w, h);
  svg << fmt::format("<title>polygon {} (OBJ face {}, line {}) of {}</title>\n", polygon, poly.obj_face,
                     poly.line, s.path);
  svg << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n<g fill=\"none\" stroke=\"#bbbbbb\" stroke-width=\"0.6\">\n";
  for (std::size_t t = 0; t < lit.mesh.triangle_count(); ++t) {
    if (lit.mesh.triangle_polygon[t] != polygon) continue;
    const auto& f = lit.mesh.triangles[t];
    svg << "<polygon points=\"" << pt(lit.mesh.positions[std::size_t(f[0])]) << ' '
        << pt(lit.mesh.positions[std::size_t(f[1])]) << ' ' << pt(lit.mesh.positions[std::size_t(f[2])]) << "\"/>\n";
  }
  svg << "</g>\n<polygon fill=\"none\" stroke=\"black\" stroke-width=\"2\" points=\"";
  for (const Vec3& v : poly.vertices) svg << pt(v) << ' ';
  svg << "\"/>\n<g stroke-width=\"2.5\" stroke-linecap=\"round\">\n";
  if (std::size_t(polygon) < lit.boundary_edges.size())
    for (std::size_t k = 0; k < lit.boundary_edges[std::size_t(polygon)].size(); ++k) {
      const auto& e = lit.boundary_edges[std::size_t(polygon)][k];
      const Vec2 a = xy(e[0]), b = xy(e[1]);
      svg << fmt::format("<line x1=\"{:.3f}\" y1=\"{:.3f}\" x2=\"{:.3f}\" y2=\"{:.3f}\" stroke=\"{}\"/>\n", a.x,
                         a.y, b.x, b.y, kind_colour(lit.boundary_edge_kinds[std::size_t(polygon)][k]));
    }
  svg << "</g>\n<text x=\"20\" y=\"14\" font-family=\"sans-serif\" font-size=\"12\">D0 red, D1 blue, D2 green; "
         "mesh grey</text>\n</svg>\n";
  write_file_atomically(path, svg.str());
}

}  // namespace penumbra
