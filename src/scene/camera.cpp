// The camera file (keys: README.md, section 'File formats'), read with nlohmann::json.
// nlohmann keeps no positions in the parsed value, so a field's line is found by
// searching the text for its key: camera files are one small flat object.
#include "scene/camera.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <numbers>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "util/error.h"
#include "util/text_file.h"

namespace penumbra {
namespace {

using nlohmann::json;

constexpr int kMaxImageSide = 16384;
constexpr int kDefaultImageSide = 512;
// eye and look_at closer than this fraction of their coordinates differ by
// rounding noise only: the view direction would be meaningless.
constexpr double kSamePointRelative = 1e-12;
// sin(angle) between up and the view direction below which the camera's right
// vector (their cross product) is dominated by rounding.
constexpr double kMinUpSine = 1e-6;

/// 1-based line of a 0-based byte offset.
int line_at(const std::string& text, std::size_t offset) {
  offset = std::min(offset, text.size());
  return 1 + int(std::count(text.begin(), text.begin() + std::ptrdiff_t(offset), '\n'));
}

/// 1-based column of a 0-based byte offset.
std::size_t column_at(const std::string& text, std::size_t offset) {
  offset = std::min(offset, text.size());
  std::size_t column = 1;
  for (; offset > 0 && text[offset - 1] != '\n'; --offset) ++column;
  return column;
}

/// Line of the first `"key"` followed by ':', or 0 when it is not there.
int key_line(const std::string& text, const std::string& key) {
  const std::string quoted = "\"" + key + "\"";
  for (std::size_t at = text.find(quoted); at != std::string::npos; at = text.find(quoted, at + 1)) {
    const std::size_t next = text.find_first_not_of(" \t\r\n", at + quoted.size());
    if (next != std::string::npos && text[next] == ':') return line_at(text, at);
  }
  return 0;
}

/// "...parse error at line 3, column 1: syntax error ..." -> "syntax error ...".
std::string strip_json_prefix(const std::string& what) {
  const std::size_t column = what.find("column ");
  const std::size_t colon = what.find(": ", column == std::string::npos ? 0 : column);
  return colon == std::string::npos ? what : what.substr(colon + 2);
}

json parse_json(const std::string& text, const std::string& path) {
  try {
    return json::parse(text);
  } catch (const json::parse_error& e) {
    // e.byte is 1-based: the byte at which parsing failed.
    const std::size_t at = e.byte > 0 ? e.byte - 1 : 0;
    throw InputError(
        path, line_at(text, at),
        fmt::format("malformed JSON at column {}: {}", column_at(text, at), strip_json_prefix(e.what())));
  } catch (const json::exception& e) {
    // e.g. "number overflow parsing '1e999'": no position, find the literal.
    const std::string what = e.what();
    const std::size_t open = what.find('\''), close = what.rfind('\'');
    int line = 0;
    if (open != std::string::npos && close > open) {
      const std::size_t at = text.find(what.substr(open + 1, close - open - 1));
      if (at != std::string::npos) line = line_at(text, at);
    }
    throw InputError(path, line, "malformed JSON: " + strip_json_prefix(what));
  }
}

struct Doc {
  const json& root;
  const std::string& text;
  const std::string& path;

  [[noreturn]] void fail(const std::string& key, const std::string& msg) const {
    throw InputError(path, key_line(text, key), msg);
  }
  const json& need(const std::string& key, const char* expected) const {
    const auto it = root.find(key);
    if (it == root.end())
      throw InputError(path, 0, fmt::format("missing key \"{}\" (expected {})", key, expected));
    return *it;
  }
  Vec3 vec3(const std::string& key) const;
  double fov(const std::string& key) const;
  int side(const std::string& key) const;
};

/// A value for messages, shortened.
std::string shown(const json& j) {
  std::string s = j.dump();
  return s.size() > 40 ? s.substr(0, 37) + "..." : s;
}

Vec3 Doc::vec3(const std::string& key) const {
  const json& j = need(key, "[x, y, z]");
  bool ok = j.is_array() && j.size() == 3;
  for (std::size_t i = 0; ok && i < 3; ++i) ok = j[i].is_number() && std::isfinite(j[i].get<double>());
  if (!ok) fail(key, fmt::format("\"{}\" must be an array of 3 finite numbers, got {}", key, shown(j)));
  return {j[0].get<double>(), j[1].get<double>(), j[2].get<double>()};
}

double Doc::fov(const std::string& key) const {
  const json& j = need(key, "a number of degrees in (0, 180)");
  if (!j.is_number()) fail(key, fmt::format("\"{}\" must be a number, got {}", key, shown(j)));
  const double f = j.get<double>();
  if (!(std::isfinite(f) && f > 0 && f < 180))
    fail(key, fmt::format("\"{}\" is {}: the vertical field of view must be in (0, 180) degrees", key, f));
  return f;
}

int Doc::side(const std::string& key) const {
  const auto it = root.find(key);
  if (it == root.end()) return kDefaultImageSide;
  const json& j = *it;
  const bool integral =
      j.is_number_integer() || (j.is_number_float() && std::nearbyint(j.get<double>()) == j.get<double>());
  if (!integral) fail(key, fmt::format("\"{}\" must be an integer, got {}", key, shown(j)));
  const double v = j.get<double>();
  if (v < 1 || v > kMaxImageSide)
    fail(key, fmt::format("\"{}\" is {}: it must be in [1, {}] pixels", key, shown(j), kMaxImageSide));
  return int(v);
}

/// |a| without the overflow or underflow of squaring its components.
double magnitude(const Vec3& a) {
  const double m = max_abs_component(a);
  return m > 0 ? m * length(a / m) : 0;
}

void check_view(const CameraSpec& c, const Doc& doc) {
  for (const auto& [key, p] : {std::pair{"eye", c.eye}, std::pair{"look_at", c.look_at}})
    if (max_abs_component(p) > kMaxCoordinate)
      doc.fail(key, fmt::format("\"{}\" has a coordinate of {:.3g}, beyond the {:.0e} that single-precision ray "
                                "tracing can take",
                                key, max_abs_component(p), kMaxCoordinate));
  const Vec3 dir = c.look_at - c.eye;
  if (!is_finite(dir))
    doc.fail("look_at", "\"look_at\" and \"eye\" are too far apart: their difference overflows");
  const double scale = std::max(max_abs_component(c.eye), max_abs_component(c.look_at));
  if (magnitude(dir) <= kSamePointRelative * scale || magnitude(dir) == 0)
    doc.fail("look_at", fmt::format("\"look_at\" is the same point as \"eye\" (distance {:.3g}): "
                                    "no view direction",
                                    magnitude(dir)));
  if (max_abs_component(c.up) == 0) doc.fail("up", "\"up\" is the zero vector");
  const double sine = length(cross(direction_of(dir), direction_of(c.up)));
  if (sine < kMinUpSine)
    doc.fail("up", fmt::format("\"up\" is parallel to the view direction (angle {:.3g} degrees)",
                               std::asin(std::min(sine, 1.0)) * 180 / std::numbers::pi));
}

}  // namespace

namespace {

/// The camera of one JSON object; `text` finds the lines of its keys (empty:
/// no lines, as for the entries of a list, whose keys repeat).
CameraSpec camera_of(const json& root, const std::string& text, const std::string& path_for_errors) {
  if (!root.is_object())
    throw InputError(path_for_errors, 0,
                     fmt::format("expected a JSON object {{\"eye\": ..., ...}}, got {}", shown(root)));
  const Doc doc{root, text, path_for_errors};
  CameraSpec c;
  c.eye = doc.vec3("eye");
  c.look_at = doc.vec3("look_at");
  c.up = doc.vec3("up");
  c.fov_y_deg = doc.fov("fov_y_deg");
  c.width = doc.side("width");
  c.height = doc.side("height");
  check_view(c, doc);
  return c;
}

}  // namespace

CameraSpec parse_camera(const std::string& text, const std::string& path_for_errors) {
  return camera_of(parse_json(text, path_for_errors), text, path_for_errors);
}

std::vector<CameraSpec> parse_cameras(const std::string& text, const std::string& path_for_errors) {
  const json root = parse_json(text, path_for_errors);
  if (!root.is_array()) return {camera_of(root, text, path_for_errors)};
  if (root.empty()) throw InputError(path_for_errors, 0, "an empty list of cameras");
  std::vector<CameraSpec> out;
  for (std::size_t k = 0; k < root.size(); ++k) {
    try {
      out.push_back(camera_of(root[k], "", path_for_errors));
    } catch (const InputError& e) {
      throw InputError(path_for_errors, 0, fmt::format("camera {} of {}: {}", k + 1, root.size(), e.message()));
    }
  }
  return out;
}

namespace {

std::string camera_text(const std::string& path) {
  std::string text, why;
  // A camera is a few hundred bytes; 64 MB holds a walkthrough of 100,000 of them.
  if (!read_text_file(path, &text, &why, std::uint64_t(64) << 20))
    throw InputError(path, 0, "cannot read camera file: " + why);
  return text;
}

}  // namespace

CameraSpec load_camera(const std::string& path) { return parse_camera(camera_text(path), path); }

std::vector<CameraSpec> load_cameras(const std::string& path) { return parse_cameras(camera_text(path), path); }

std::optional<std::string> camera_beside(const std::string& scene_path) {
  std::filesystem::path p(scene_path);
  p.replace_extension(".camera.json");
  std::error_code ec;
  if (std::filesystem::is_regular_file(p, ec)) return p.string();
  return std::nullopt;
}

}  // namespace penumbra
