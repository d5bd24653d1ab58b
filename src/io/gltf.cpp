// The lit mesh as glTF 2.0 (README.md, section 'File formats').
//
// One mesh of one triangle primitive, non-interleaved float attributes:
// POSITION (metres, +Y up, relative to the mesh node's translation so that
// float keeps its precision far from the origin), COLOR_0 (linear radiance
// after the recorded exposure, clamped to [0, 1]), _RADIOSITY (B in W/m^2,
// unclamped) and _POLYGON (the OBJ face), with 32-bit indices. The material
// is unlit (KHR_materials_unlit) so that viewers show the light as solved.
// The scene's camera, when there is one, is a second node.
#include "io/gltf.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "io/atomic_file.h"
#include "io/ply.h"
#include "util/error.h"
#include "util/path.h"
#include "util/text_file.h"

namespace penumbra {
namespace {

static_assert(std::endian::native == std::endian::little, "glTF buffers are copied in native byte order");

using nlohmann::json;
constexpr double kPi = 3.14159265358979323846;
constexpr std::size_t kFloat = 5126, kUnsignedInt = 5125;
constexpr int kArrayBuffer = 34962, kElementArrayBuffer = 34963;
constexpr std::uint32_t kMagic = 0x46546C67, kJsonChunk = 0x4E4F534A, kBinChunk = 0x004E4942;

constexpr char kBase64Digits[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

bool is_binary(const std::string& path) { return lower_extension(path) == ".glb"; }

/// A +Z-up scene's direction turned -90 degrees about X to glTF's +Y up (a
/// rotation, so windings and handedness are kept).
Vec3 turned_y_up(const Vec3& p, bool z_up) { return z_up ? Vec3{p.x, p.z, -p.y} : p; }

/// Scene coordinates to glTF's: turned to +Y up, then metres.
Vec3 to_gltf(const Vec3& p, const GltfWriteOptions& o) { return turned_y_up(p, o.z_up) * o.metres_per_unit; }

Vec3 from_gltf(const Vec3& q, double metres_per_unit, bool z_up) {
  const Vec3 p = q / metres_per_unit;
  return z_up ? Vec3{p.x, -p.z, p.y} : p;
}

/// The binary buffer and the views and accessors into it.
struct Buffer {
  std::string bytes;
  json views = json::array(), accessors = json::array();

  int add(const void* data, std::size_t size, int target) {
    bytes.resize((bytes.size() + 3) / 4 * 4, '\0');  // every view 4-byte aligned
    views.push_back({{"buffer", 0}, {"byteOffset", bytes.size()}, {"byteLength", size}, {"target", target}});
    bytes.append(static_cast<const char*>(data), size);
    return int(views.size()) - 1;
  }
  int accessor(const void* data, std::size_t count, int component, const char* type, int target) {
    const std::size_t width = std::string_view(type) == "VEC3" ? 3 : 1;
    const int view = add(data, count * width * 4, target);
    accessors.push_back({{"bufferView", view}, {"componentType", component}, {"count", count}, {"type", type}});
    return int(accessors.size()) - 1;
  }
};

std::vector<float> floats(std::size_t n, const auto& value_of) {
  std::vector<float> out;
  out.reserve(3 * n);
  for (std::size_t v = 0; v < n; ++v)
    for (int a = 0; a < 3; ++a) out.push_back(float(value_of(v)[a]));
  return out;
}

/// POSITION relative to `origin`, with the min and max glTF requires (taken
/// from the floats as written, so they match the data exactly).
int position_accessor(Buffer& buf, const std::vector<float>& p) {
  std::array<float, 3> lo{p[0], p[1], p[2]}, hi = lo;
  for (std::size_t i = 0; i < p.size(); ++i) {
    lo[i % 3] = std::min(lo[i % 3], p[i]);
    hi[i % 3] = std::max(hi[i % 3], p[i]);
  }
  const int a = buf.accessor(p.data(), p.size() / 3, kFloat, "VEC3", kArrayBuffer);
  buf.accessors[a]["min"] = lo;
  buf.accessors[a]["max"] = hi;
  return a;
}

int add_positions(Buffer& buf, const Mesh& mesh, const GltfWriteOptions& o, const Vec3& origin) {
  return position_accessor(
      buf, floats(mesh.vertex_count(), [&](std::size_t v) { return to_gltf(mesh.positions[v], o) - origin; }));
}

/// The shadow boundaries as lines coloured by kind (D0 red, D1 blue, D2
/// green, `_KIND` 0, 1, 2) on a node of a second scene: viewers show the
/// default scene, the lit mesh, and a user may switch to this one.
void add_boundaries(json& j, Buffer& buf, const GltfWriteOptions& o, const Vec3& origin) {
  if (o.edges.empty()) return;
  std::vector<float> p, colour, kind;
  for (std::size_t e = 0; e < o.edges.size(); ++e)
    for (const Vec3& end : o.edges[e]) {
      const Vec3 q = to_gltf(end, o) - origin;
      const int k = std::min<int>(e < o.edge_kinds.size() ? o.edge_kinds[e] : 2, 2);
      p.insert(p.end(), {float(q.x), float(q.y), float(q.z)});
      const Rgb c = discontinuity_colour(k);
      colour.insert(colour.end(), {c.r, c.g, c.b});
      kind.push_back(float(k));
    }
  const std::size_t n = kind.size();
  json attributes = {{"POSITION", position_accessor(buf, p)},
                     {"COLOR_0", buf.accessor(colour.data(), n, kFloat, "VEC3", kArrayBuffer)},
                     {"_KIND", buf.accessor(kind.data(), n, kFloat, "SCALAR", kArrayBuffer)}};
  j["meshes"].push_back({{"name", "shadow boundaries"},
                         {"primitives", {{{"attributes", attributes}, {"mode", 1}, {"material", 0}}}}});
  j["nodes"].push_back({{"name", "shadow boundaries"}, {"mesh", 1}, {"translation", {origin.x, origin.y, origin.z}}});
  j["scenes"].push_back({{"name", "shadow boundaries: D0 red, D1 blue, D2 green"}, {"nodes", {j["nodes"].size() - 1}}});
}

json attributes(Buffer& buf, const Mesh& mesh, std::span<const int> obj_face, const GltfWriteOptions& o,
                const Vec3& origin) {
  const auto radiosity = [&](std::size_t v) { return mesh.radiosity.empty() ? Rgb() : mesh.radiosity[v]; };
  const std::vector<float> b = floats(mesh.vertex_count(), radiosity);
  std::vector<float> colour(b.size());
  for (std::size_t i = 0; i < b.size(); ++i)
    colour[i] = float(std::clamp(double(b[i]) / kPi * o.exposure, 0.0, 1.0));
  std::vector<float> polygon(mesh.vertex_count());
  for (std::size_t v = 0; v < polygon.size(); ++v) {
    const int p = v < mesh.vertex_polygon.size() ? mesh.vertex_polygon[v] : 0;
    polygon[v] = float(obj_face.empty() || p < 0 ? p : obj_face[std::size_t(p)]);
  }
  const std::size_t n = mesh.vertex_count();
  return {{"POSITION", add_positions(buf, mesh, o, origin)},
          {"COLOR_0", buf.accessor(colour.data(), n, kFloat, "VEC3", kArrayBuffer)},
          {"_RADIOSITY", buf.accessor(b.data(), n, kFloat, "VEC3", kArrayBuffer)},
          {"_POLYGON", buf.accessor(polygon.data(), n, kFloat, "SCALAR", kArrayBuffer)}};
}

/// The unit quaternion (x, y, z, w) of the rotation whose columns are the
/// orthonormal right-handed basis (x, y, z) (Shoemake 1985).
std::array<double, 4> quaternion(const Vec3& x, const Vec3& y, const Vec3& z) {
  const double trace = x.x + y.y + z.z;
  std::array<double, 4> q{};
  if (trace > 0) {
    const double s = 2 * std::sqrt(1 + trace);
    q = {(y.z - z.y) / s, (z.x - x.z) / s, (x.y - y.x) / s, s / 4};
  } else if (x.x >= y.y && x.x >= z.z) {
    const double s = 2 * std::sqrt(1 + x.x - y.y - z.z);
    q = {s / 4, (y.x + x.y) / s, (z.x + x.z) / s, (y.z - z.y) / s};
  } else if (y.y >= z.z) {
    const double s = 2 * std::sqrt(1 + y.y - x.x - z.z);
    q = {(y.x + x.y) / s, s / 4, (z.y + y.z) / s, (z.x - x.z) / s};
  } else {
    const double s = 2 * std::sqrt(1 + z.z - x.x - y.y);
    q = {(z.x + x.z) / s, (z.y + y.z) / s, s / 4, (x.y - y.x) / s};
  }
  const double len = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  for (double& c : q) c /= len;
  return q;
}

/// The camera node: glTF cameras look down their local -Z with +Y up.
/// `size` is the scene's extent in metres, for the clip distances.
std::pair<json, json> camera(const GltfView& view, const GltfWriteOptions& o, double size) {
  const Vec3 eye = to_gltf(view.eye, o);
  const Vec3 back = normalize(eye - to_gltf(view.look_at, o));
  const Vec3 right = normalize(cross(turned_y_up(view.up, o.z_up), back));
  const double reach = length(eye) + size;  // covers the scene from the eye, wherever the eye is
  json cam = {{"type", "perspective"},
              {"perspective",
               {{"yfov", view.fov_y_deg * kPi / 180}, {"aspectRatio", view.aspect},
                {"znear", 1e-3 * size}, {"zfar", 4 * reach}}}};
  json node = {{"name", "camera"}, {"camera", 0}, {"translation", {eye.x, eye.y, eye.z}},
               {"rotation", quaternion(right, cross(back, right), back)}};
  return {cam, node};
}

json document(Buffer& buf, const Mesh& mesh, std::span<const int> obj_face, const GltfWriteOptions& o) {
  Bounds3 box;
  for (const Vec3& p : mesh.positions) box.extend(to_gltf(p, o));
  const Vec3 origin = (box.lo + box.hi) * 0.5;
  const double size = std::max(length(box.hi - box.lo), 1e-30);
  json primitive = {{"attributes", attributes(buf, mesh, obj_face, o, origin)}, {"mode", 4}, {"material", 0}};
  std::vector<std::uint32_t> indices;
  for (const auto& t : mesh.triangles)
    for (int i : t) indices.push_back(std::uint32_t(i));
  primitive["indices"] = buf.accessor(indices.data(), indices.size(), kUnsignedInt, "SCALAR", kElementArrayBuffer);
  json j;
  j["asset"] = {{"version", "2.0"}, {"generator", "Penumbra " + o.version},
                {"extras", {{"penumbra_version", o.version}, {"exposure", o.exposure},
                            {"unit", o.unit}, {"metres_per_unit", o.metres_per_unit},
                            {"scene_up_axis", o.z_up ? "+Z" : "+Y"},
                            {"COLOR_0", "clamp(exposure * radiance, 0, 1), linear"},
                            {"_RADIOSITY", "radiosity B = pi * radiance, W/m^2"},
                            {"_POLYGON", "0-based OBJ face"},
                            {"_KIND", "scene 1, shadow boundaries: 0 D0, 1 D1, 2 D2"}}}};
  j["extensionsUsed"] = {"KHR_materials_unlit"};
  j["materials"] = json::array({{{"name", "radiosity (unlit)"},
                                 {"pbrMetallicRoughness",
                                  {{"baseColorFactor", {1, 1, 1, 1}}, {"metallicFactor", 0}, {"roughnessFactor", 1}}},
                                 {"extensions", {{"KHR_materials_unlit", json::object()}}}}});
  j["meshes"] = json::array({{{"name", "lit mesh"}, {"primitives", {primitive}}}});
  j["nodes"] = json::array({{{"name", "lit mesh"}, {"mesh", 0}, {"translation", {origin.x, origin.y, origin.z}}}});
  if (o.camera) {
    auto [cam, node] = camera(*o.camera, o, size);
    j["cameras"] = json::array({cam});
    j["nodes"].push_back(node);
  }
  j["scenes"] = json::array({{{"name", "lit mesh"}, {"nodes", o.camera ? json{0, 1} : json{0}}}});
  j["scene"] = 0;
  add_boundaries(j, buf, o, origin);
  buf.bytes.resize((buf.bytes.size() + 3) / 4 * 4, '\0');
  j["bufferViews"] = buf.views;
  j["accessors"] = buf.accessors;
  return j;
}

std::string base64(const std::string& in) {
  const char* digits = kBase64Digits;
  std::string out;
  out.reserve((in.size() + 2) / 3 * 4);
  for (std::size_t i = 0; i < in.size(); i += 3) {
    const std::size_t left = in.size() - i;
    std::uint32_t n = std::uint32_t(std::uint8_t(in[i])) << 16;
    if (left > 1) n |= std::uint32_t(std::uint8_t(in[i + 1])) << 8;
    if (left > 2) n |= std::uint8_t(in[i + 2]);
    out += digits[(n >> 18) & 63];
    out += digits[(n >> 12) & 63];
    out += left > 1 ? digits[(n >> 6) & 63] : '=';
    out += left > 2 ? digits[n & 63] : '=';
  }
  return out;
}

void put32(std::string& out, std::uint32_t v) { out.append(reinterpret_cast<const char*>(&v), 4); }

/// GLB: a 12-byte header, then the JSON chunk (padded with spaces) and the
/// binary chunk (padded with zeros), each 4-byte aligned.
std::string glb(std::string text, const std::string& bin) {
  text.resize((text.size() + 3) / 4 * 4, ' ');
  std::string out;
  put32(out, kMagic);
  put32(out, 2);
  put32(out, std::uint32_t(12 + 8 + text.size() + 8 + bin.size()));
  put32(out, std::uint32_t(text.size()));
  put32(out, kJsonChunk);
  out += text;
  put32(out, std::uint32_t(bin.size()));
  put32(out, kBinChunk);
  return out + bin;
}

// ---------------------------------------------------------------- reading

/// The document and its binary buffer (the GLB chunk, or buffer 0's data
/// URI or file beside the document).
struct Source {
  std::string path;
  json doc;
  std::string bin;
  [[noreturn]] void fail(const std::string& message) const { throw InputError(path, 0, message); }
};

/// A non-negative integer: nlohmann would cast a float or a negative number
/// to std::size_t silently (undefined behaviour when out of range).
std::size_t whole(const Source& src, const json& j, const char* what) {
  if (j.is_number_unsigned() || (j.is_number_integer() && j.get<std::int64_t>() >= 0)) return j.get<std::size_t>();
  src.fail(std::string(what) + " is " + j.dump().substr(0, 40) + ", not a non-negative integer");
}

/// whole() of obj[key], or `fallback` when the key is absent.
std::size_t whole_or(const Source& src, const json& obj, const char* key, std::size_t fallback) {
  return obj.contains(key) ? whole(src, obj[key], key) : fallback;
}

std::uint32_t get32(const std::string& s, std::size_t at) {
  std::uint32_t v = 0;
  std::memcpy(&v, s.data() + at, 4);
  return v;
}

std::string unbase64(const Source& src, std::string_view in) {
  std::string out;
  std::uint32_t acc = 0;
  int bits = 0;
  for (char c : in) {
    if (c == '=') break;
    const char* at = std::strchr(kBase64Digits, c);
    if (c == '\0' || !at) src.fail("buffer 0: its data URI is not base64");
    acc = (acc << 6) | std::uint32_t(at - kBase64Digits);
    if ((bits += 6) >= 8) out += char((acc >> (bits -= 8)) & 0xFF);
  }
  return out;
}

void split_glb(Source& src, const std::string& bytes) {
  if (bytes.size() < 20 || get32(bytes, 4) != 2) src.fail("not a glTF 2.0 binary (GLB version 2)");
  const std::size_t json_size = get32(bytes, 12);
  if (get32(bytes, 16) != kJsonChunk || 20 + json_size > bytes.size()) src.fail("GLB: no JSON chunk");
  src.doc = json::parse(bytes.substr(20, json_size));
  const std::size_t at = 20 + json_size;
  if (at + 8 > bytes.size()) return;
  const std::size_t bin_size = get32(bytes, at);
  if (get32(bytes, at + 4) != kBinChunk || at + 8 + bin_size > bytes.size()) src.fail("GLB: a broken BIN chunk");
  src.bin = bytes.substr(at + 8, bin_size);
}

void load_buffer(Source& src) {
  const json& buffers = src.doc.value("buffers", json::array());
  if (buffers.empty()) return;
  const std::string uri = buffers[0].value("uri", "");
  if (uri.rfind("data:", 0) == 0) {
    const std::size_t comma = uri.find(";base64,");
    if (comma == std::string::npos) src.fail("buffer 0: only base64 data URIs are read");
    src.bin = unbase64(src, std::string_view(uri).substr(comma + 8));
  } else if (!uri.empty()) {
    const std::string file = (std::filesystem::path(src.path).parent_path() / uri).string();
    std::string why;
    if (!read_text_file(file, &src.bin, &why)) src.fail("buffer 0 (" + file + "): " + why);
  }
  if (src.bin.size() < whole_or(src, buffers[0], "byteLength", 0)) src.fail("buffer 0 is shorter than its byteLength");
}

Source parse(const std::string& path) {
  Source src{path, {}, {}};
  std::string bytes;
  std::string why;
  if (!read_text_file(path, &bytes, &why)) src.fail(why);
  try {
    if (bytes.size() >= 4 && get32(bytes, 0) == kMagic)
      split_glb(src, bytes);
    else
      src.doc = json::parse(bytes);
  } catch (const json::exception& e) {
    src.fail(std::string("not glTF: ") + e.what());
  }
  const bool v2 = src.doc.is_object() && src.doc.contains("asset") && src.doc["asset"].is_object() &&
                  src.doc["asset"].value("version", json()) == "2.0";
  if (!v2) src.fail("not glTF 2.0 (asset.version is not \"2.0\")");
  load_buffer(src);
  return src;
}

/// Accessor `index` as doubles, `width` per element (normalized integers to [0, 1]).
std::vector<double> read_accessor(const Source& src, const json& index, std::size_t width) {
  const json& a = src.doc.at("accessors").at(whole(src, index, "an accessor index"));
  const std::size_t type = whole(src, a.at("componentType"), "componentType");
  constexpr std::pair<std::size_t, std::size_t> sizes[] = {{5121, 1}, {5123, 2}, {5125, 4}, {5126, 4}};
  const auto* size = std::find_if(std::begin(sizes), std::end(sizes), [&](auto p) { return p.first == type; });
  if (size == std::end(sizes) || !a.contains("bufferView")) src.fail("an accessor of an unsupported kind");
  const std::string kind = a.at("type");
  const std::size_t count = whole(src, a.at("count"), "count"), columns = kind == "SCALAR" ? 1 : kind == "VEC3" ? 3 : kind == "VEC4" ? 4 : 0;
  if (columns < width) src.fail("accessor " + index.dump() + " is " + kind + ", not a " + std::to_string(width) + "-vector");
  const json& view = src.doc.at("bufferViews").at(whole(src, a.at("bufferView"), "bufferView"));
  const std::size_t element = columns * size->second, stride = whole_or(src, view, "byteStride", element);
  const std::size_t view_start = whole_or(src, view, "byteOffset", 0);
  const std::size_t view_length = whole(src, view.at("byteLength"), "byteLength");
  const std::size_t offset = whole_or(src, a, "byteOffset", 0);
  // Every bound checked without overflow: the view inside the buffer, the
  // accessor's elements inside the view.
  const bool fits = stride >= element && view_start <= src.bin.size() && view_length <= src.bin.size() - view_start &&
                    offset <= view_length && (count == 0 || ((count - 1) <= (view_length - offset) / stride &&
                                                             (count - 1) * stride + element <= view_length - offset));
  if (!fits) src.fail("accessor " + index.dump() + " reaches past its buffer view or buffer");
  const std::size_t start = view_start + offset;
  const double scale = a.value("normalized", false) ? 1.0 / double((1ull << (8 * size->second)) - 1) : 1.0;
  std::vector<double> out;
  out.reserve(count * width);
  for (std::size_t i = 0; i < count; ++i)
    for (std::size_t c = 0; c < width; ++c) {
      const char* at = src.bin.data() + start + i * stride + c * size->second;
      std::uint32_t u = 0;
      float f = 0;
      std::memcpy(type == kFloat ? static_cast<void*>(&f) : &u, at, size->second);
      out.push_back(type == kFloat ? double(f) : double(u) * scale);
    }
  return out;
}

using Matrix = std::array<double, 16>;  // column-major, as glTF

Matrix multiply(const Matrix& a, const Matrix& b) {
  Matrix m{};
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r)
      for (int k = 0; k < 4; ++k) m[c * 4 + r] += a[k * 4 + r] * b[c * 4 + k];
  return m;
}

/// A node's local transform: its matrix, or translation * rotation * scale.
Matrix local_transform(const json& node) {
  if (node.contains("matrix")) return node["matrix"].get<Matrix>();
  const auto t = node.value("translation", std::array<double, 3>{0, 0, 0});
  const auto q = node.value("rotation", std::array<double, 4>{0, 0, 0, 1});
  const auto s = node.value("scale", std::array<double, 3>{1, 1, 1});
  const double x = q[0], y = q[1], z = q[2], w = q[3];
  const Matrix r = {1 - 2 * (y * y + z * z), 2 * (x * y + z * w), 2 * (x * z - y * w), 0,
                    2 * (x * y - z * w), 1 - 2 * (x * x + z * z), 2 * (y * z + x * w), 0,
                    2 * (x * z + y * w), 2 * (y * z - x * w), 1 - 2 * (x * x + y * y), 0,
                    t[0], t[1], t[2], 1};
  Matrix m = r;
  for (int c = 0; c < 3; ++c)
    for (int k = 0; k < 3; ++k) m[c * 4 + k] *= s[std::size_t(c)];
  return m;
}

Vec3 apply(const Matrix& m, const Vec3& p) {
  return {m[0] * p.x + m[4] * p.y + m[8] * p.z + m[12], m[1] * p.x + m[5] * p.y + m[9] * p.z + m[13],
          m[2] * p.x + m[6] * p.y + m[10] * p.z + m[14]};
}

/// How glTF positions go back to the scene's: Penumbra's own files say.
struct Reading {
  double metres_per_unit = 1, exposure = 1;
  bool z_up = false;
};

void append_primitive(const Source& src, const json& prim, const Matrix& m, const Reading& r, Mesh& mesh) {
  if (whole_or(src, prim, "mode", 4) != 4) src.fail("a primitive that is not a triangle list (mode 4)");
  const json& at = prim.at("attributes");
  if (!at.contains("_RADIOSITY") && !at.contains("COLOR_0"))
    src.fail("a primitive with neither _RADIOSITY nor COLOR_0: there is no light to show");
  const std::vector<double> p = read_accessor(src, at.at("POSITION"), 3);
  const bool exact = at.contains("_RADIOSITY");
  const std::vector<double> b = read_accessor(src, at.at(exact ? "_RADIOSITY" : "COLOR_0"), 3);
  const std::size_t n = p.size() / 3, base = mesh.vertex_count();
  std::vector<double> poly = at.contains("_POLYGON") ? read_accessor(src, at["_POLYGON"], 1) : std::vector<double>(n, 0);
  if (b.size() != p.size() || poly.size() != n) src.fail("a primitive whose attributes differ in count");
  const double to_b = exact ? 1.0 : kPi / r.exposure;
  for (std::size_t v = 0; v < n; ++v) {
    if (!(poly[v] >= 0 && poly[v] < 2147483647.0)) src.fail("a _POLYGON value that is no face index");
    mesh.positions.push_back(from_gltf(apply(m, {p[3 * v], p[3 * v + 1], p[3 * v + 2]}), r.metres_per_unit, r.z_up));
    mesh.radiosity.push_back(Rgb(float(b[3 * v] * to_b), float(b[3 * v + 1] * to_b), float(b[3 * v + 2] * to_b)));
    mesh.vertex_polygon.push_back(int(poly[v]));
  }
  std::vector<double> idx;
  if (prim.contains("indices")) {
    if (src.doc.at("accessors").at(whole(src, prim["indices"], "indices")).at("componentType") == kFloat)
      src.fail("indices stored as floats");
    idx = read_accessor(src, prim["indices"], 1);
  } else {
    for (std::size_t v = 0; v < n; ++v) idx.push_back(double(v));
  }
  for (std::size_t t = 0; t + 2 < idx.size(); t += 3) {
    std::array<int, 3> tri{};
    for (int k = 0; k < 3; ++k) {
      if (idx[t + std::size_t(k)] >= double(n)) src.fail("an index past the primitive's vertices");
      tri[std::size_t(k)] = int(base + std::size_t(idx[t + std::size_t(k)]));
    }
    mesh.triangles.push_back(tri);
    mesh.triangle_polygon.push_back(mesh.vertex_polygon[std::size_t(tri[0])]);
  }
}

void append_node(const Source& src, std::size_t index, const Matrix& parent, const Reading& r, Mesh& mesh,
                 std::vector<bool>& seen) {
  const json& nodes = src.doc.at("nodes");
  if (index >= nodes.size()) src.fail("a node index out of range");
  if (seen.size() < nodes.size()) seen.resize(nodes.size(), false);
  if (seen[index]) src.fail("node " + std::to_string(index) + " is reached twice: glTF's nodes form a forest");
  seen[index] = true;
  const json& node = nodes[index];
  const Matrix m = multiply(parent, local_transform(node));
  if (node.contains("mesh"))
    for (const json& prim : src.doc.at("meshes").at(whole(src, node["mesh"], "mesh")).at("primitives"))
      append_primitive(src, prim, m, r, mesh);
  for (const json& child : node.value("children", json::array()))
    append_node(src, whole(src, child, "a child index"), m, r, mesh, seen);
}

/// The file's meshes as one, in scene coordinates when Penumbra wrote it.
Mesh read_meshes(const Source& src) {
  const json extras = src.doc.at("asset").value("extras", json::object());
  Reading r;
  r.metres_per_unit = extras.value("metres_per_unit", 1.0);
  r.exposure = extras.value("exposure", 1.0);
  r.z_up = extras.value("scene_up_axis", std::string("+Y")) == "+Z";
  if (!(r.metres_per_unit > 0) || !(r.exposure > 0) || !std::isfinite(r.metres_per_unit) || !std::isfinite(r.exposure))
    src.fail("asset.extras: metres_per_unit and exposure must be finite and positive");
  Mesh mesh;
  const Matrix identity = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  const json& scene = src.doc.at("scenes").at(whole_or(src, src.doc, "scene", 0));
  std::vector<bool> seen;
  for (const json& n : scene.value("nodes", json::array())) append_node(src, whole(src, n, "a node index"), identity, r, mesh, seen);
  return mesh;
}

}  // namespace

void write_gltf(const std::string& path, const Mesh& mesh, std::span<const int> obj_face, const GltfWriteOptions& o) {
  check_lit_mesh(path, mesh, obj_face);
  if (mesh.triangle_count() == 0) throw RunError(path + ": the lit mesh has no triangles to write");
  if (!(o.exposure >= 0) || !std::isfinite(o.exposure) || !(o.metres_per_unit > 0) ||
      !std::isfinite(o.metres_per_unit))
    throw RunError(path + ": exposure and unit must be finite and positive");
  Buffer buf;
  json j = document(buf, mesh, obj_face, o);
  const bool binary = is_binary(path);
  json buffer = {{"byteLength", buf.bytes.size()}};
  if (!binary) buffer["uri"] = "data:application/octet-stream;base64," + base64(buf.bytes);
  j["buffers"] = json::array({buffer});
  write_file_atomically(path, binary ? glb(j.dump(), buf.bytes) : j.dump(1) + "\n");
}

Mesh read_gltf(const std::string& path) {
  Mesh mesh;
  try {
    mesh = read_meshes(parse(path));
  } catch (const json::exception& e) {
    throw InputError(path, 0, std::string("a glTF field is missing or of the wrong type: ") + e.what());
  }
  if (mesh.triangle_count() == 0) throw InputError(path, 0, "no triangles in its default scene");
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v)
    if (!is_finite(mesh.positions[v]) || max_abs_component(mesh.positions[v]) > kMaxCoordinate ||
        !mesh.radiosity[v].finite() || std::min({mesh.radiosity[v].r, mesh.radiosity[v].g, mesh.radiosity[v].b}) < 0)
      throw InputError(path, 0,
                       "vertex " + std::to_string(v) + ": a position beyond 1e12 or a radiosity not finite and non-negative");
  return mesh;
}

}  // namespace penumbra
