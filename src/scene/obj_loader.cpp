// OBJ + MTL loading on top of tinyobjloader (DESIGN.md §3).
//
// tinyobjloader keeps no line numbers, so a light pre-scan of the text records
// where every vertex, face, mtllib, usemtl and material colour is; messages
// name FILE:LINE from it. The pre-scan also catches what tinyobjloader would
// silently turn into something else: "nan"/"inf" coordinates (it reads them as
// 0) and faces with fewer than 3 indices (it drops them, which would shift the
// face numbering).
#include "scene/obj_loader.h"

#include <tiny_obj_loader.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <set>
#include <sstream>

#include "util/error.h"
#include "util/log.h"

namespace penumbra {
namespace {

constexpr const char* kChannel[3] = {"red", "green", "blue"};

// ---- text helpers -------------------------------------------------------------

/// The whole file, or nothing (errno says why) when it cannot be read.
bool read_text(const std::string& path, std::string* text) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  text->assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  return !in.bad();
}

/// Lines as tinyobjloader counts them: "\n", "\r\n" and a lone "\r" each end one.
std::vector<std::string> split_lines(const std::string& text) {
  std::vector<std::string> lines;
  std::string cur;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (c != '\n' && c != '\r') {
      cur += c;
      continue;
    }
    if (c == '\r' && i + 1 < text.size() && text[i + 1] == '\n') ++i;
    lines.push_back(std::move(cur));
    cur.clear();
  }
  if (!cur.empty()) lines.push_back(std::move(cur));
  return lines;
}

std::vector<std::string> tokens_of(const std::string& line) {
  std::istringstream in(line);
  std::vector<std::string> out;
  for (std::string t; in >> t;) out.push_back(t);
  return out;
}

/// Rest of the line after a keyword and one separator, trailing blanks removed
/// (how tinyobjloader reads `newmtl` names and `mtllib` arguments).
std::string rest_after_keyword(const std::string& line, std::size_t keyword_len) {
  std::size_t start = line.find_first_not_of(" \t");
  start = start == std::string::npos ? line.size() : std::min(line.size(), start + keyword_len + 1);
  const std::size_t end = line.find_last_not_of(" \t\r");
  return end == std::string::npos || end < start ? std::string() : line.substr(start, end + 1 - start);
}

/// `mtllib` arguments split like tinyobjloader does: on spaces, "\ " escapes one.
std::vector<std::string> split_mtllib(const std::string& s) {
  std::vector<std::string> out;
  std::string cur;
  bool escaping = false;
  for (char c : s) {
    if (!escaping && c == '\\') {
      escaping = true;
      continue;
    }
    if (!escaping && c == ' ') {
      if (!cur.empty()) out.push_back(cur);
      cur.clear();
      continue;
    }
    escaping = false;
    cur += c;
  }
  if (!cur.empty()) out.push_back(cur);
  return out;
}

/// strtod on a whole token; accepts "nan" and "inf" so they can be reported.
bool parse_number(const std::string& s, double* out) {
  char* end = nullptr;
  *out = std::strtod(s.c_str(), &end);
  return end != s.c_str() && *end == '\0';
}

void warn(std::vector<std::string>* warnings, const std::string& text) {
  log_warning("{}", text);
  if (warnings) warnings->push_back(text);
}

// ---- OBJ pre-scan ----------------------------------------------------------------

struct Directive {
  int line = 0;
  std::vector<std::string> args;
};

struct ObjScan {
  std::vector<int> vertex_lines;  // vertex index -> line
  std::vector<int> face_lines;    // face index -> line
  std::vector<Directive> mtllibs, usemtls;
};

void check_vertex_line(const std::vector<std::string>& tok, const std::string& path, int line,
                       std::size_t index) {
  for (std::size_t c = 1; c < tok.size() && c <= 3; ++c) {
    double v = 0;
    if (parse_number(tok[c], &v) && !std::isfinite(v))
      throw InputError(
          path, line,
          fmt::format("vertex {} has a non-finite {} coordinate ({})", index + 1, "xyz"[c - 1], tok[c]));
  }
}

void check_face_line(const std::vector<std::string>& tok, const std::string& path, int line) {
  // tinyobjloader drops faces with fewer than 3 indices; catch them here.
  const std::size_t n = tok.size() - 1;
  if (n < 3)
    throw InputError(path, line,
                     fmt::format("face has {} vertices; a face needs at least 3 "
                                 "distinct vertices",
                                 n));
}

ObjScan scan_obj(const std::string& text, const std::string& path) {
  ObjScan scan;
  const std::vector<std::string> lines = split_lines(text);
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const int line = int(i) + 1;
    const std::vector<std::string> tok = tokens_of(lines[i]);
    if (tok.empty()) continue;
    const std::string& key = tok[0];
    if (key == "v") {
      check_vertex_line(tok, path, line, scan.vertex_lines.size());
      scan.vertex_lines.push_back(line);
    } else if (key == "f") {
      check_face_line(tok, path, line);
      scan.face_lines.push_back(line);
    } else if (key == "mtllib") {
      scan.mtllibs.push_back({line, split_mtllib(rest_after_keyword(lines[i], 6))});
    } else if (key == "usemtl") {
      scan.usemtls.push_back({line, {tok.begin() + 1, tok.end()}});
    }
  }
  return scan;
}

// ---- MTL pre-scan ----------------------------------------------------------------

struct MtlEntry {
  std::string name, file;
  int line = 0;      // of its `newmtl`
  Directive kd, ke;  // line 0 when absent
};

/// Materials of one MTL file in the order tinyobjloader stores them: a
/// material is kept when the next `newmtl` starts and it has a name, and the
/// last one is always kept.
std::vector<MtlEntry> scan_mtl(const std::string& text, const std::string& file) {
  std::vector<MtlEntry> out;
  MtlEntry cur{"", file, 0, {}, {}};
  const std::vector<std::string> lines = split_lines(text);
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const int line = int(i) + 1;
    const std::vector<std::string> tok = tokens_of(lines[i]);
    if (tok.empty()) continue;
    if (tok[0] == "newmtl" && tok.size() > 1) {
      if (!cur.name.empty()) out.push_back(cur);
      cur = MtlEntry{rest_after_keyword(lines[i], 6), file, line, {}, {}};
    } else if (tok[0] == "Kd") {
      cur.kd = {line, {tok.begin() + 1, tok.end()}};
    } else if (tok[0] == "Ke") {
      cur.ke = {line, {tok.begin() + 1, tok.end()}};
    }
  }
  out.push_back(cur);
  return out;
}

/// Where tinyobjloader looks for an MTL: beside the OBJ, joined as it joins.
std::string mtl_path(const std::string& obj_path, const std::string& name) {
  const std::size_t slash = obj_path.find_last_of("/\\");
  if (slash == std::string::npos || slash == 0) return name;
  return obj_path.substr(0, slash) + "/" + name;
}

void scan_mtllib_line(const Directive& d, const std::string& obj_path, std::set<std::string>& loaded,
                      std::vector<MtlEntry>& entries, std::vector<std::string>* warnings) {
  bool read_one = false;
  for (const std::string& name : d.args) {
    const std::string file = mtl_path(obj_path, name);
    std::string text;
    if (!read_text(file, &text))
      throw InputError(
          obj_path, d.line,
          fmt::format("material library '{}' not found ({}: {})", name, file, std::strerror(errno)));
    if (loaded.count(name)) continue;
    if (read_one) {  // tinyobjloader reads only the first new library of a line
      warn(warnings, fmt::format("{}:{}: material library '{}' ignored: put each library on "
                                 "its own mtllib line",
                                 obj_path, d.line, name));
      continue;
    }
    loaded.insert(name);
    read_one = true;
    for (MtlEntry& e : scan_mtl(text, file)) entries.push_back(std::move(e));
  }
}

std::vector<MtlEntry> scan_libraries(const ObjScan& scan, const std::string& obj_path,
                                     std::vector<std::string>* warnings) {
  std::set<std::string> loaded;
  std::vector<MtlEntry> entries;
  for (const Directive& d : scan.mtllibs) {
    if (d.args.empty()) warn(warnings, fmt::format("{}:{}: mtllib names no file", obj_path, d.line));
    scan_mtllib_line(d, obj_path, loaded, entries, warnings);
  }
  return entries;
}

// ---- material checks --------------------------------------------------------------

/// A channel as written in the file (so "nan" is seen), else tinyobjloader's value.
double channel(const Directive& d, const tinyobj::real_t* parsed, int c) {
  double v = 0;
  if (std::size_t(c) < d.args.size() && parse_number(d.args[std::size_t(c)], &v)) return v;
  return double(parsed[c]);
}

void check_reflectance(const MtlEntry& e, const tinyobj::real_t* kd) {
  const int line = e.kd.line ? e.kd.line : e.line;
  for (int c = 0; c < 3; ++c) {
    const double v = channel(e.kd, kd, c);
    if (v >= 0 && v < 1) continue;
    const std::string why = !std::isfinite(v) ? std::string("not finite; it must be in [0, 1)")
                            : v < 0           ? fmt::format("{:.6g} below the allowed [0, 1)", -v)
                                              : std::string(
                                                    "outside [0, 1): a reflectance must be below 1, "
                                                              "no surface reflects all the light it receives");
    throw InputError(
        e.file, line,
        fmt::format("Kd of material '{}' is {:.6g} in the {} channel, {}", e.name, v, kChannel[c], why));
  }
}

void check_emission(const MtlEntry& e, const tinyobj::real_t* ke) {
  const int line = e.ke.line ? e.ke.line : e.line;
  for (int c = 0; c < 3; ++c) {
    const double v = channel(e.ke, ke, c);
    if (std::isfinite(v) && v >= 0) continue;
    const std::string why = std::isfinite(v) ? fmt::format("must not be negative ({:.6g} below 0)", -v)
                                             : std::string("must be finite");
    throw InputError(e.file, line,
                     fmt::format("Ke of material '{}' is {:.6g} in the {} channel: "
                                 "emitted radiance {}",
                                 e.name, v, kChannel[c], why));
  }
}

/// The k-th pre-scanned entry of that name, where k counts the earlier
/// materials of the same name (a name may be defined twice).
const MtlEntry* entry_for(const std::vector<tinyobj::material_t>& mats, std::size_t i,
                          const std::vector<MtlEntry>& entries) {
  std::size_t k = 0;
  for (std::size_t j = 0; j < i; ++j) k += mats[j].name == mats[i].name;
  for (const MtlEntry& e : entries)
    if (e.name == mats[i].name && k-- == 0) return &e;
  return nullptr;
}

Material to_material(const tinyobj::material_t& m) {
  // Kd just below 1 in double may round up to 1 in float: keep it below 1.
  const float below_one = std::nextafter(1.0f, 0.0f);
  auto kd = [&](int c) { return std::min(float(m.diffuse[c]), below_one); };
  return {m.name, Rgb(kd(0), kd(1), kd(2)),
          Rgb(float(m.emission[0]), float(m.emission[1]), float(m.emission[2]))};
}

std::vector<Material> convert_materials(const std::vector<tinyobj::material_t>& mats,
                                        const std::vector<MtlEntry>& entries) {
  std::vector<Material> out;
  for (std::size_t i = 0; i < mats.size(); ++i) {
    if (const MtlEntry* e = entry_for(mats, i, entries)) {
      check_reflectance(*e, mats[i].diffuse);
      check_emission(*e, mats[i].emission);
    }
    out.push_back(to_material(mats[i]));
  }
  return out;
}

void check_usemtl(const ObjScan& scan, const std::vector<tinyobj::material_t>& mats,
                  const std::string& path) {
  std::set<std::string> names;
  std::string known;
  for (const auto& m : mats) {
    if (names.insert(m.name).second && !m.name.empty()) known += (known.empty() ? "" : ", ") + m.name;
  }
  for (const Directive& d : scan.usemtls) {
    const std::string name = d.args.empty() ? "" : d.args[0];
    if (name.empty() || !names.count(name))
      throw InputError(path, d.line,
                       fmt::format("usemtl '{}': material is not defined in any "
                                   "material library (defined: {})",
                                   name, known.empty() ? "none" : known));
  }
}

// ---- tinyobjloader ---------------------------------------------------------------

/// "line N" in a tinyobjloader error message, or 0.
int line_in_message(const std::string& msg) {
  const std::size_t at = msg.find("line ");
  return at == std::string::npos ? 0 : std::atoi(msg.c_str() + at + 5);
}

tinyobj::ObjReader parse_with_tinyobj(const std::string& path) {
  tinyobj::ObjReaderConfig config;
  config.triangulate = false;  // keep n-gons: they are the scene's polygons
  config.vertex_color = false;
  tinyobj::ObjReader reader;
  if (!reader.ParseFromFile(path, config)) {
    std::string msg = reader.Error();
    msg = msg.substr(0, msg.find('\n'));
    throw InputError(path, line_in_message(msg), "tinyobjloader cannot parse it: " + msg);
  }
  return reader;
}

void check_vertices_finite(const tinyobj::attrib_t& attrib, const ObjScan& scan, const std::string& path) {
  for (std::size_t i = 0; i < attrib.vertices.size(); ++i) {
    if (std::isfinite(double(attrib.vertices[i]))) continue;
    const std::size_t v = i / 3;
    const int line = v < scan.vertex_lines.size() ? scan.vertex_lines[v] : 0;
    throw InputError(path, line,
                     fmt::format("vertex {} has a non-finite {} coordinate ({})", v + 1, "xyz"[i % 3],
                                 double(attrib.vertices[i])));
  }
}

// ---- faces ----------------------------------------------------------------------

/// Largest distance between two vertices: a face's size (its longest diagonal).
double face_size(const std::vector<Vec3>& pts) {
  double d = 0;
  for (std::size_t i = 0; i < pts.size(); ++i)
    for (std::size_t j = i + 1; j < pts.size(); ++j) d = std::max(d, distance(pts[i], pts[j]));
  return d;
}

/// Removes vertices within `tol` of their predecessor (cyclically).
std::vector<Vec3> drop_repeated_vertices(const std::vector<Vec3>& pts, double tol) {
  std::vector<Vec3> out;
  for (const Vec3& p : pts)
    if (out.empty() || distance(out.back(), p) > tol) out.push_back(p);
  while (out.size() > 1 && distance(out.back(), out.front()) <= tol) out.pop_back();
  return out;
}

/// Vertices that differ from every earlier one by more than `tol`.
int distinct_count(const std::vector<Vec3>& pts, double tol) {
  int n = 0;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    bool seen = false;
    for (std::size_t j = 0; j < i && !seen; ++j) seen = distance(pts[i], pts[j]) <= tol;
    n += !seen;
  }
  return n;
}

struct FaceSink {
  Scene& scene;
  const std::string& path;
  SceneTolerances tol;
  const LoadOptions& options;
  std::vector<std::string>* warnings;

  void add(const std::vector<Vec3>& raw, int material, int face, int line);

 private:
  void push(std::vector<Vec3> verts, int material, int face, int line);
  void split(const std::vector<Vec3>& pts, double size, double deviation, int material, int face, int line);
};

void FaceSink::push(std::vector<Vec3> verts, int material, int face, int line) {
  ScenePolygon p;
  p.vertices = std::move(verts);
  p.material = material;
  p.obj_face = face;
  p.line = line;
  p.update_geometry();
  scene.polygons.push_back(std::move(p));
}

void FaceSink::split(const std::vector<Vec3>& pts, double size, double deviation, int material, int face,
                     int line) {
  int kept = 0;
  for (const auto& t : triangulate_polygon(pts)) {
    std::vector<Vec3> tri{pts[std::size_t(t[0])], pts[std::size_t(t[1])], pts[std::size_t(t[2])]};
    // A sliver from collinear vertices carries no area: not worth a polygon.
    if (polygon_area(tri) < tol.length * size) continue;
    push(std::move(tri), material, face, line);
    ++kept;
  }
  warn(warnings, fmt::format("{}:{}: face is non-planar by {:.4g} ({:.3g}% of its size); split "
                             "into {} triangles",
                             path, line, deviation, 100 * deviation / size, kept));
}

void FaceSink::add(const std::vector<Vec3>& raw, int material, int face, int line) {
  const std::vector<Vec3> pts = drop_repeated_vertices(raw, tol.length);
  const int distinct = distinct_count(pts, tol.length);
  if (distinct < 3)
    throw InputError(path, line,
                     fmt::format("face has only {} distinct vertices (of {}; closer "
                                 "than {:.3g} count as one), needs 3",
                                 distinct, raw.size(), tol.length));
  const double size = face_size(pts);
  // Zero area: no wider than "the same point" anywhere along its size.
  const double area = polygon_area(pts), min_area = tol.length * size;
  if (area < min_area) {
    warn(warnings, fmt::format("{}:{}: face has zero area ({:.3g}, below {:.3g}); skipped", path, line, area,
                               min_area));
    return;
  }
  const double deviation = planarity_deviation(pts);
  if (deviation <= tol.planarity) return push(pts, material, face, line);
  if (deviation <= options.max_nonplanar_fraction * size)
    return split(pts, size, deviation, material, face, line);
  throw InputError(path, line,
                   fmt::format("face is non-planar by {:.4g} ({:.3g}% of its size; at "
                               "most {:.3g}% can be split into triangles)",
                               deviation, 100 * deviation / size, 100 * options.max_nonplanar_fraction));
}

std::vector<Vec3> face_positions(const tinyobj::attrib_t& attrib, const tinyobj::mesh_t& mesh,
                                 std::size_t first, int count, const std::string& path, int line) {
  const long long n = (long long)(attrib.vertices.size() / 3);
  std::vector<Vec3> pts;
  for (int k = 0; k < count; ++k) {
    const long long v = mesh.indices[first + std::size_t(k)].vertex_index;
    if (v < 0 || v >= n)
      throw InputError(path, line,
                       fmt::format("face refers to vertex {}, outside the {} vertices "
                                   "defined (1..{})",
                                   v + 1, n, n));
    const auto* c = &attrib.vertices[std::size_t(3 * v)];
    pts.emplace_back(double(c[0]), double(c[1]), double(c[2]));
  }
  return pts;
}

/// Faces tinyobjloader read, over all shapes (they come in file order).
std::size_t count_faces(const std::vector<tinyobj::shape_t>& shapes) {
  std::size_t n = 0;
  for (const auto& s : shapes) n += s.mesh.num_face_vertices.size();
  return n;
}

/// Index of the default grey material, added (with one warning) on first need.
int default_material(Scene& scene, int& index, const std::string& path, int line,
                     std::vector<std::string>* warnings) {
  if (index >= 0) return index;
  index = int(scene.materials.size());
  scene.materials.push_back({"default", Rgb(0.5f), Rgb(0.0f)});
  warn(warnings, fmt::format("{}:{}: face has no material (no usemtl before it); using a default "
                             "grey (Kd 0.5) for it and every other such face",
                             path, line));
  return index;
}

void add_faces(const tinyobj::ObjReader& reader, const ObjScan& scan, FaceSink& sink) {
  int face = 0, grey = -1;
  for (const auto& shape : reader.GetShapes()) {
    const tinyobj::mesh_t& mesh = shape.mesh;
    std::size_t first = 0;
    for (std::size_t f = 0; f < mesh.num_face_vertices.size(); ++f, ++face) {
      const int count = int(mesh.num_face_vertices[f]);
      const int line = scan.face_lines[std::size_t(face)];
      int material = mesh.material_ids[f];
      if (material < 0) material = default_material(sink.scene, grey, sink.path, line, sink.warnings);
      sink.add(face_positions(reader.GetAttrib(), mesh, first, count, sink.path, line), material, face, line);
      first += std::size_t(count);
    }
  }
}

}  // namespace

Scene load_obj(const std::string& path, const LoadOptions& options, std::vector<std::string>* warnings) {
  std::string text;
  if (!read_text(path, &text))
    throw InputError(path, 0, fmt::format("cannot read OBJ file: {}", std::strerror(errno)));
  const ObjScan scan = scan_obj(text, path);
  const std::vector<MtlEntry> entries = scan_libraries(scan, path, warnings);
  const tinyobj::ObjReader reader = parse_with_tinyobj(path);
  check_vertices_finite(reader.GetAttrib(), scan, path);
  check_usemtl(scan, reader.GetMaterials(), path);

  Scene scene;
  scene.path = path;
  scene.materials = convert_materials(reader.GetMaterials(), entries);
  const std::size_t faces = count_faces(reader.GetShapes());
  if (faces == 0) throw InputError(path, 0, "OBJ has no faces (no `f` lines): nothing to light");
  if (faces != scan.face_lines.size())
    throw InputError(path, 0,
                     fmt::format("tinyobjloader read {} faces but the file has {} `f` "
                                 "lines",
                                 faces, scan.face_lines.size()));
  scene.obj_face_count = int(faces);
  // Tolerances scale with the scene, so the bounds come first: all vertices.
  const auto& v = reader.GetAttrib().vertices;
  for (std::size_t i = 0; i + 2 < v.size(); i += 3)
    scene.bounds.extend(Vec3(double(v[i]), double(v[i + 1]), double(v[i + 2])));
  FaceSink sink{scene, path, SceneTolerances::of(scene), options, warnings};
  add_faces(reader, scan, sink);
  if (scene.polygons.empty())
    throw InputError(path, 0, fmt::format("all {} faces have zero area: nothing to light", faces));
  scene.finalize();
  return scene;
}

}  // namespace penumbra
