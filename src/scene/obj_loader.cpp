// OBJ + MTL loading on top of tinyobjloader (conventions: README.md, section 'File formats').
//
// tinyobjloader keeps no line numbers, so a light pre-scan of the text records
// where every vertex, face, mtllib, usemtl and material colour is; messages
// name FILE:LINE from it. The pre-scan splits lines and fields exactly as
// tinyobjloader does, and catches what it would silently turn into something
// else: "nan"/"inf" coordinates and malformed numbers (it reads them as 0),
// malformed or overflowing indices (atoi), faces with fewer than 3 indices
// (it drops them, which would shift the face numbering) or more than 255 (it
// keeps the count in a byte), NUL bytes (it ends a line there), exponents of
// 10 digits or more (its int overflows); it never sees the `vw` and `t`
// extensions, which it mishandles. tinyobjloader then parses the very texts
// the pre-scan read; it never opens a file itself.
#include "scene/obj_loader.h"

#include <tiny_obj_loader.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <string_view>

#include "util/error.h"
#include "util/log.h"
#include "util/text_file.h"

namespace penumbra {
namespace {

constexpr const char* kChannel[3] = {"red", "green", "blue"};

// ---- text helpers -------------------------------------------------------------

/// Lines as tinyobjloader counts them: "\n", "\r\n" and a lone "\r" each end one.
/// A UTF-8 byte-order mark before the first line (some Windows editors write
/// one) is no part of it: left in, it would hide the first directive.
void strip_byte_order_mark(std::string& text) {
  if (text.starts_with("\xEF\xBB\xBF")) text.erase(0, 3);
}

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

bool is_blank(char c) { return c == ' ' || c == '\t'; }
bool is_digit(char c) { return c >= '0' && c <= '9'; }

/// Digits in the exponent of a field that tinyobjloader's number parser
/// (tryParseDouble) reads as a number, 0 when it has none. That parser
/// overflows a signed int (undefined behaviour) on exponents of 10 digits.
std::size_t exponent_digits(std::string_view s) {
  std::size_t i = s.starts_with('+') || s.starts_with('-') ? 1 : 0;
  const bool leading_dot = i < s.size() && s[i] == '.';
  std::size_t digits = 0;
  for (; !leading_dot && i < s.size() && is_digit(s[i]); ++i) ++digits;
  if (!leading_dot && digits == 0) return 0;
  if (i < s.size() && s[i] == '.') ++i;
  while (i < s.size() && is_digit(s[i])) ++i;
  if (i == s.size() || (s[i] != 'e' && s[i] != 'E')) return 0;
  if (++i < s.size() && (s[i] == '+' || s[i] == '-')) ++i;
  std::size_t n = 0;
  for (; i < s.size() && is_digit(s[i]); ++i) ++n;
  return n;
}

// tinyobjloader's exponent stays within int up to 9 digits.
constexpr std::size_t kMaxExponentDigits = 9;

/// What would make tinyobjloader misread a line, or misbehave on it, whatever
/// the directive: a NUL byte (it ends the line there, the pre-scan would not,
/// and the two would read different files) and a number with an exponent too
/// long for it.
void check_text_line(const std::string& line, const std::string& path, int line_no) {
  const std::size_t nul = line.find('\0');
  if (nul != std::string::npos)
    throw InputError(path, line_no, fmt::format("NUL byte at column {}: not a text file", nul + 1));
  for (std::size_t i = 0; i < line.size();) {
    while (i < line.size() && is_blank(line[i])) ++i;
    std::size_t j = i;
    while (j < line.size() && !is_blank(line[j])) ++j;
    const std::string_view field(line.data() + i, j - i);
    if (exponent_digits(field) > kMaxExponentDigits)
      throw InputError(path, line_no,
                       fmt::format("number '{}' has an exponent of {} digits; at most {} can be read", field,
                                   exponent_digits(field), kMaxExponentDigits));
    i = j;
  }
}

/// Fields of a line as tinyobjloader separates them: by spaces and tabs only
/// (a vertical tab or form feed is part of a field to it).
std::vector<std::string> tokens_of(const std::string& line) {
  std::vector<std::string> out;
  for (std::size_t i = 0; i < line.size();) {
    while (i < line.size() && is_blank(line[i])) ++i;
    std::size_t j = i;
    while (j < line.size() && !is_blank(line[j])) ++j;
    if (j > i) out.push_back(line.substr(i, j - i));
    i = j;
  }
  return out;
}

/// Whether the line, past leading blanks, starts with `key` followed by a
/// blank: how tinyobjloader recognises `newmtl`, `mtllib`, `v`, `f`, `Kd`...
bool has_keyword(const std::string& line, std::string_view key) {
  const std::size_t at = line.find_first_not_of(" \t");
  return at != std::string::npos && line.compare(at, key.size(), key) == 0 && at + key.size() < line.size() &&
         is_blank(line[at + key.size()]);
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

/// A number tinyobjloader reads whole: [sign] digits [. [digits]] or
/// [sign] . digits, then an optional exponent [eE] [sign] digits. Anything
/// else it reads as a prefix ("1,5" is 1, "0x10" is 0) or as 0 without a word.
bool is_decimal(const std::string& s) {
  std::size_t i = 0, digits = 0;
  const std::size_t n = s.size();
  if (i < n && (s[i] == '+' || s[i] == '-')) ++i;
  for (; i < n && is_digit(s[i]); ++i) ++digits;
  if (i < n && s[i] == '.')
    for (++i; i < n && is_digit(s[i]); ++i) ++digits;
  if (digits == 0) return false;
  if (i < n && (s[i] == 'e' || s[i] == 'E')) {
    if (++i < n && (s[i] == '+' || s[i] == '-')) ++i;
    std::size_t exponent_digits = 0;
    for (; i < n && is_digit(s[i]); ++i) ++exponent_digits;
    if (exponent_digits == 0) return false;
  }
  return i == n;
}

/// An OBJ index as tinyobjloader reads it with atoi: [sign] digits, within
/// int (atoi's overflow would silently pick another vertex).
bool is_index(std::string_view s) {
  std::size_t i = s.starts_with('+') || s.starts_with('-') ? 1 : 0;
  if (i == s.size() || s.size() - i > 10) return false;
  long long v = 0;
  for (; i < s.size(); ++i) {
    if (!is_digit(s[i])) return false;
    v = 10 * v + (s[i] - '0');
  }
  return v <= std::numeric_limits<int>::max();
}

/// A value for messages: NaN without the sign that arithmetic may leave on it.
double shown(double v) { return std::isnan(v) ? std::abs(v) : v; }

void warn(std::vector<std::string>* warnings, const std::string& text) {
  log_warning("{}", text);
  if (warnings) warnings->push_back(text);
}

// ---- OBJ pre-scan ----------------------------------------------------------------

struct Directive {
  int line = 0;
  std::vector<std::string> args;
};

/// What a scene exported from a DCC tool brings that Penumbra ignores: the
/// first line of each kind, so that each is warned about once.
struct Ignored {
  std::map<std::string, std::pair<std::string, int>> first;  // kind -> (file, line)
  void note(const std::string& kind, const std::string& file, int line) { first.try_emplace(kind, file, line); }
};

struct ObjScan {
  std::vector<int> vertex_lines;  // vertex index -> line
  std::vector<int> face_lines;    // face index -> line
  std::vector<Directive> mtllibs, usemtls;
  std::string text;  // what tinyobjloader parses: the lines, some blanked
  Ignored ignored;
};

/// The warning for each kind of ignored input, with what to do about it.
std::string ignored_warning(const std::string& kind) {
  if (kind == "vn") return "vertex normals (vn) are ignored: faces are flat, and the light is what is interpolated";
  if (kind == "vt") return "texture coordinates (vt) are ignored: a material is one Kd colour";
  if (kind == "specular") return "specular terms (Ks, Ns, illum) are ignored: every surface is diffuse (Kd)";
  if (kind == "texture") return "texture maps (map_...) are ignored: a material is one Kd colour";
  return kind + " is ignored";
}


/// tinyobjloader extensions Penumbra has no use for and that it mishandles:
/// `vw` (skin weights) converts a joint index beyond int to int (undefined
/// behaviour), `t` (tags) allocates up to 3 x 8192 values per line and copies
/// them into every shape (a 57 KB file took over 4 GB). Their lines reach it
/// blank, so line numbers stay.
bool hidden_from_tinyobj(const std::string& key) { return key == "vw" || key == "t"; }

// tinyobjloader keeps a face's vertex count in an unsigned char.
constexpr std::size_t kMaxFaceVertices = 255;

/// tinyobjloader reads a missing or malformed coordinate as 0 without a word;
/// the pre-scan refuses them instead.
void check_vertex_line(const std::vector<std::string>& tok, const std::string& path, int line,
                       std::size_t index) {
  if (tok.size() < 4)
    throw InputError(path, line,
                     fmt::format("vertex {} has {} coordinates; a vertex needs x y z", index + 1, tok.size() - 1));
  for (std::size_t c = 1; c <= 3; ++c) {
    double v = 0;
    if (parse_number(tok[c], &v) && !std::isfinite(v))
      throw InputError(
          path, line,
          fmt::format("vertex {} has a non-finite {} coordinate ({})", index + 1, "xyz"[c - 1], tok[c]));
    if (!is_decimal(tok[c]))
      throw InputError(path, line,
                       fmt::format("vertex {}: the {} coordinate '{}' is not a number", index + 1, "xyz"[c - 1],
                                   tok[c]));
  }
}

/// `i`, `i/t`, `i//n` or `i/t/n` with integer indices, as tinyobjloader reads them.
bool is_face_vertex(std::string_view field) {
  const std::size_t a = field.find('/');
  if (!is_index(field.substr(0, a))) return false;
  if (a == std::string_view::npos) return true;
  const std::string_view rest = field.substr(a + 1);
  const std::size_t b = rest.find('/');
  if (b == std::string_view::npos) return is_index(rest);
  return (b == 0 || is_index(rest.substr(0, b))) && is_index(rest.substr(b + 1));
}

void check_face_line(const std::vector<std::string>& tok, const std::string& path, int line) {
  // tinyobjloader drops faces with fewer than 3 indices; catch them here.
  const std::size_t n = tok.size() - 1;
  if (n < 3)
    throw InputError(path, line,
                     fmt::format("face has {} vertices; a face needs at least 3 "
                                 "distinct vertices",
                                 n));
  if (n > kMaxFaceVertices)
    throw InputError(path, line,
                     fmt::format("face has {} vertices; at most {} are supported (split it into smaller "
                                 "polygons)",
                                 n, kMaxFaceVertices));
  for (std::size_t k = 1; k <= n; ++k)
    if (!is_face_vertex(tok[k]))
      throw InputError(path, line,
                       fmt::format("face vertex {} is '{}', not an index (i, i/t, i//n or i/t/n with "
                                   "integers)",
                                   k, tok[k]));
}

ObjScan scan_obj(const std::string& text, const std::string& path) {
  ObjScan scan;
  const std::vector<std::string> lines = split_lines(text);
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const int line = int(i) + 1;
    check_text_line(lines[i], path, line);
    const std::vector<std::string> tok = tokens_of(lines[i]);
    const bool hidden = !tok.empty() && hidden_from_tinyobj(tok[0]);
    scan.text.append(hidden ? std::string() : lines[i]).push_back('\n');
    if (tok.empty() || hidden) continue;
    const std::string& key = tok[0];
    // A bare "v" or "f" (no blank after it) is no directive to tinyobjloader,
    // but it is refused here all the same (no coordinates, no vertices).
    if (key == "vn" || key == "vt") scan.ignored.note(key, path, line);
    if (key == "v") {
      check_vertex_line(tok, path, line, scan.vertex_lines.size());
      scan.vertex_lines.push_back(line);
    } else if (key == "f") {
      check_face_line(tok, path, line);
      scan.face_lines.push_back(line);
    } else if (has_keyword(lines[i], "mtllib")) {
      scan.mtllibs.push_back({line, split_mtllib(rest_after_keyword(lines[i], 6))});
    } else if (key.starts_with("usemtl")) {
      // tinyobjloader takes any line starting "usemtl", the name being the
      // next field ("usemtlX" names X).
      const std::vector<std::string> rest = tokens_of(lines[i].substr(lines[i].find("usemtl") + 6));
      scan.usemtls.push_back({line, {rest.begin(), rest.end()}});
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
std::vector<MtlEntry> scan_mtl(const std::string& text, const std::string& file, Ignored& ignored) {
  std::vector<MtlEntry> out;
  MtlEntry cur{"", file, 0, {}, {}};
  const std::vector<std::string> lines = split_lines(text);
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const int line = int(i) + 1;
    check_text_line(lines[i], file, line);
    const std::vector<std::string> tok = tokens_of(lines[i]);
    if (tok.empty()) continue;
    if (has_keyword(lines[i], "newmtl") && tok.size() > 1) {
      if (!cur.name.empty()) out.push_back(cur);
      cur = MtlEntry{rest_after_keyword(lines[i], 6), file, line, {}, {}};
    } else if (tok[0] == "Kd") {
      cur.kd = {line, {tok.begin() + 1, tok.end()}};
    } else if (tok[0] == "Ke") {
      cur.ke = {line, {tok.begin() + 1, tok.end()}};
    } else if (tok[0] == "Ks" || tok[0] == "Ns" || (tok[0] == "illum" && tok.size() > 1 && tok[1] != "0" && tok[1] != "1")) {
      ignored.note("specular", file, line);
    } else if (tok[0].starts_with("map_") || tok[0] == "bump" || tok[0] == "disp" || tok[0] == "decal") {
      ignored.note("texture", file, line);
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

/// The MTL files the pre-scan read, by the name mtllib gave them, and their
/// materials in tinyobjloader's order.
struct Libraries {
  std::map<std::string, std::string> texts;
  std::vector<MtlEntry> entries;
  Ignored ignored;
};

/// An MTL file holds a few lines per material: 64 MB is a million of them.
constexpr std::uint64_t kMaxMtlBytes = std::uint64_t(64) << 20;

void scan_mtllib_line(const Directive& d, const std::string& obj_path, Libraries& libs,
                      std::vector<std::string>* warnings) {
  bool read_one = false;
  for (const std::string& name : d.args) {
    const std::string file = mtl_path(obj_path, name);
    std::string text, why;
    if (!read_text_file(file, &text, &why, kMaxMtlBytes))
      throw InputError(obj_path, d.line,
                       fmt::format("material library '{}' {} ({}: {})", name,
                                   why == "no such file" ? "not found" : "cannot be read", file, why));
    strip_byte_order_mark(text);
    if (libs.texts.count(name)) continue;
    if (read_one) {  // tinyobjloader reads only the first new library of a line
      warn(warnings, fmt::format("{}:{}: material library '{}' ignored: put each library on "
                                 "its own mtllib line",
                                 obj_path, d.line, name));
      continue;
    }
    read_one = true;
    for (MtlEntry& e : scan_mtl(text, file, libs.ignored)) libs.entries.push_back(std::move(e));
    libs.texts.emplace(name, std::move(text));
  }
}

Libraries scan_libraries(const ObjScan& scan, const std::string& obj_path, std::vector<std::string>* warnings) {
  Libraries libs;
  for (const Directive& d : scan.mtllibs) {
    if (d.args.empty()) warn(warnings, fmt::format("{}:{}: mtllib names no file", obj_path, d.line));
    scan_mtllib_line(d, obj_path, libs, warnings);
  }
  return libs;
}

// ---- material checks --------------------------------------------------------------

/// The first channel of a colour that fails `ok`, with its value, checking
/// both the value as written (when it reads as a number, so "nan", which
/// tinyobjloader reads as 0, is seen) and the value tinyobjloader stored, which
/// is what the scene gets (it reads "0e500" as NaN).
std::optional<std::pair<int, double>> bad_channel(const Directive& d, const tinyobj::real_t* stored,
                                                  bool (*ok)(double)) {
  for (int c = 0; c < 3; ++c) {
    double written = 0;
    if (std::size_t(c) < d.args.size() && parse_number(d.args[std::size_t(c)], &written) && !ok(written))
      return std::pair{c, written};
    if (!ok(double(stored[c]))) return std::pair{c, shown(double(stored[c]))};
  }
  return std::nullopt;
}

bool valid_reflectance(double v) { return v >= 0 && v < 1; }

// Ke is kept in single precision: a larger value would become infinite.
constexpr double kMaxEmission = double(std::numeric_limits<float>::max());
bool valid_emission(double v) { return v >= 0 && v <= kMaxEmission; }

/// Why a reflectance v that failed valid_reflectance is refused.
std::string reflectance_problem(double v) {
  return !std::isfinite(v) ? std::string("not finite; it must be in [0, 1)")
         : v < 0           ? fmt::format("{:.6g} below the allowed [0, 1)", -v)
                           : std::string(
                                 "outside [0, 1): a reflectance must be below 1, "
                                 "no surface reflects all the light it receives");
}

/// Why an emission v that failed valid_emission is refused.
std::string emission_problem(double v) {
  return !std::isfinite(v) ? std::string("must be finite")
         : v < 0           ? fmt::format("must not be negative ({:.6g} below 0)", -v)
                           : fmt::format("must be at most {:.6g} (single precision)", kMaxEmission);
}

/// Throws at the first channel of colour `d` (stored as `stored`) that fails
/// `ok`: "KEY of material 'NAME' is V in the C channel", then `join` and
/// `problem(V)`.
void check_colour(const MtlEntry& e, const Directive& d, const tinyobj::real_t* stored, const char* key,
                  bool (*ok)(double), const char* join, std::string (*problem)(double)) {
  const auto bad = bad_channel(d, stored, ok);
  if (!bad) return;
  const auto [c, v] = *bad;
  throw InputError(e.file, d.line ? d.line : e.line,
                   fmt::format("{} of material '{}' is {:.6g} in the {} channel{}{}", key, e.name, v, kChannel[c],
                               join, problem(v)));
}

/// A colour line holds one number (grey: g = b = r, as MTL defines it) or
/// three; a word where a number belongs is refused (tinyobjloader reads it as 0).
void check_colour_syntax(const MtlEntry& e, const Directive& d, const char* key) {
  if (d.line == 0) return;
  if (d.args.size() != 1 && d.args.size() != 3)
    throw InputError(e.file, d.line, fmt::format("{} of material '{}' has {} values; give one (grey) or three (r g b)",
                                                 key, e.name, d.args.size()));
  double v = 0;
  for (std::size_t c = 0; c < d.args.size(); ++c)
    if (!parse_number(d.args[c], &v))
      throw InputError(e.file, d.line, fmt::format("{} of material '{}': '{}' is not a number", key, e.name, d.args[c]));
}

void check_reflectance(const MtlEntry& e, const tinyobj::real_t* kd) {
  check_colour_syntax(e, e.kd, "Kd");
  check_colour(e, e.kd, kd, "Kd", valid_reflectance, ", ", reflectance_problem);
}

void check_emission(const MtlEntry& e, const tinyobj::real_t* ke) {
  check_colour_syntax(e, e.ke, "Ke");
  check_colour(e, e.ke, ke, "Ke", valid_emission, ": emitted radiance ", emission_problem);
}

/// `Kd 0.5` and `Ke 5` are grey: tinyobjloader leaves green and blue at 0.
void spread_grey(const MtlEntry& e, tinyobj::material_t& m) {
  if (e.kd.args.size() == 1) m.diffuse[1] = m.diffuse[2] = m.diffuse[0];
  if (e.ke.args.size() == 1) m.emission[1] = m.emission[2] = m.emission[0];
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

/// Every material is checked on the values it will hold. Its line comes from
/// the pre-scan; one the pre-scan did not see (the two parsers disagreeing)
/// is named by the OBJ file.
std::vector<Material> convert_materials(const std::vector<tinyobj::material_t>& mats,
                                        const std::vector<MtlEntry>& entries, const std::string& obj_path) {
  std::vector<Material> out;
  for (std::size_t i = 0; i < mats.size(); ++i) {
    const MtlEntry* found = entry_for(mats, i, entries);
    const MtlEntry e = found ? *found : MtlEntry{mats[i].name, obj_path, 0, {}, {}};
    tinyobj::material_t m = mats[i];
    check_reflectance(e, m.diffuse);
    check_emission(e, m.emission);
    spread_grey(e, m);
    out.push_back(to_material(m));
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

/// Hands tinyobjloader the MTL texts the pre-scan read and checked, instead
/// of letting it open the files again (a second read may differ, and its
/// stream throws on a folder). Each library is given once, looked up by its
/// name, else without the trailing blanks tinyobjloader keeps at the end of a
/// line (the pre-scan drops them); any other name, such as the empty one that
/// a trailing space gives it, reads as missing.
class ScannedLibraries : public tinyobj::MaterialReader {
 public:
  explicit ScannedLibraries(const std::map<std::string, std::string>& texts) : texts_(texts) {}
  bool operator()(const std::string& name, std::vector<tinyobj::material_t>* materials,
                  std::map<std::string, int>* names, std::string* warn, std::string* err) override {
    auto it = texts_.find(name);
    if (it == texts_.end()) it = texts_.find(name.substr(0, name.find_last_not_of(" \t") + 1));
    if (it == texts_.end()) return false;
    if (given_.insert(it->first).second) {
      std::istringstream in(it->second);
      tinyobj::LoadMtl(names, materials, &in, warn, err);
    }
    return true;
  }

 private:
  const std::map<std::string, std::string>& texts_;
  std::set<std::string> given_;
};

struct ParsedObj {
  tinyobj::attrib_t attrib;
  std::vector<tinyobj::shape_t> shapes;
  std::vector<tinyobj::material_t> materials;
};

/// tinyobjloader on the very text the pre-scan checked (`ObjScan::text`).
ParsedObj parse_with_tinyobj(const std::string& text, const Libraries& libs, const std::string& path) {
  ParsedObj obj;
  std::istringstream in(text);
  ScannedLibraries reader(libs.texts);
  std::string warnings, error;
  // triangulate = false keeps n-gons (they are the scene's polygons); no vertex colours.
  if (!tinyobj::LoadObj(&obj.attrib, &obj.shapes, &obj.materials, &warnings, &error, &in, &reader, false, false)) {
    const std::string msg = error.substr(0, error.find('\n'));
    throw InputError(path, line_in_message(msg), "tinyobjloader cannot parse it: " + msg);
  }
  return obj;
}

void check_vertices(const tinyobj::attrib_t& attrib, const ObjScan& scan, const std::string& path) {
  for (std::size_t i = 0; i < attrib.vertices.size(); ++i) {
    const double c = double(attrib.vertices[i]);
    if (std::isfinite(c) && std::abs(c) <= kMaxCoordinate) continue;
    const std::size_t v = i / 3;
    const int line = v < scan.vertex_lines.size() ? scan.vertex_lines[v] : 0;
    if (!std::isfinite(c))
      throw InputError(path, line,
                       fmt::format("vertex {} has a non-finite {} coordinate ({})", v + 1, "xyz"[i % 3], shown(c)));
    throw InputError(path, line,
                     fmt::format("vertex {} has a {} coordinate of {:.6g}, beyond the {:.0e} that single-precision "
                                 "ray tracing can take",
                                 v + 1, "xyz"[i % 3], c, kMaxCoordinate));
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

/// Twice the signed area of (a, b, c) in the plane that drops `axis`.
double orient(const Vec3& a, const Vec3& b, const Vec3& c, int axis) {
  const int u = (axis + 1) % 3, v = (axis + 2) % 3;
  return (b[u] - a[u]) * (c[v] - a[v]) - (b[v] - a[v]) * (c[u] - a[u]);
}

/// Two edges of the face (0-based, edge k from vertex k to k + 1) that cross
/// properly, each one's ends strictly on either side of the other by more
/// than `tol` (a length) times the face's size; none for a simple polygon.
/// The plane is that of the face's largest fan triangle, which a bowtie, with
/// no area, still has. O(n^2) over at most 255 vertices.
std::optional<std::pair<std::size_t, std::size_t>> crossing_edges(const std::vector<Vec3>& pts, double size,
                                                                  double tol) {
  const std::size_t n = pts.size();
  Vec3 normal;
  for (std::size_t i = 1; i + 1 < n; ++i) {
    const Vec3 c = cross(pts[i] - pts[0], pts[i + 1] - pts[0]);
    if (length(c) > length(normal)) normal = c;
  }
  const int axis = std::abs(normal.x) >= std::max(std::abs(normal.y), std::abs(normal.z)) ? 0
                   : std::abs(normal.y) >= std::abs(normal.z)                           ? 1
                                                                                        : 2;
  const double eps = tol * size;
  const auto sides = [&](double a, double b) { return (a > eps && b < -eps) || (a < -eps && b > eps); };
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = i + 2; j < n; ++j) {
      if (i == 0 && j == n - 1) continue;  // adjacent through the closing edge
      const Vec3 &a = pts[i], &b = pts[(i + 1) % n], &c = pts[j], &d = pts[(j + 1) % n];
      if (sides(orient(a, b, c, axis), orient(a, b, d, axis)) && sides(orient(c, d, a, axis), orient(c, d, b, axis)))
        return std::pair{i, j};
    }
  return std::nullopt;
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
  if (const auto crossing = crossing_edges(pts, size, tol.length))
    throw InputError(path, line,
                     fmt::format("face is self-intersecting: its edges {}-{} and {}-{} cross; a face must be a "
                                 "simple polygon (split it, or export the scene triangulated)",
                                 crossing->first + 1, (crossing->first + 1) % pts.size() + 1, crossing->second + 1,
                                 (crossing->second + 1) % pts.size() + 1));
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
                               "most {:.3g}% can be split into triangles): export the scene triangulated",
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

void add_faces(const ParsedObj& obj, const ObjScan& scan, FaceSink& sink) {
  int face = 0, grey = -1;
  for (const auto& shape : obj.shapes) {
    const tinyobj::mesh_t& mesh = shape.mesh;
    std::size_t first = 0;
    for (std::size_t f = 0; f < mesh.num_face_vertices.size(); ++f, ++face) {
      const int count = int(mesh.num_face_vertices[f]);
      const int line = scan.face_lines[std::size_t(face)];
      int material = mesh.material_ids[f];
      if (material < 0) material = default_material(sink.scene, grey, sink.path, line, sink.warnings);
      sink.add(face_positions(obj.attrib, mesh, first, count, sink.path, line), material, face, line);
      first += std::size_t(count);
    }
  }
}

void warn_ignored(const Ignored& ignored, std::vector<std::string>* warnings) {
  for (const auto& [kind, where] : ignored.first)
    warn(warnings, fmt::format("{}:{}: {}", where.first, where.second, ignored_warning(kind)));
}

}  // namespace

Scene load_obj(const std::string& path, const LoadOptions& options, std::vector<std::string>* warnings) {
  std::string text, why;
  if (!read_text_file(path, &text, &why)) throw InputError(path, 0, "cannot read OBJ file: " + why);
  strip_byte_order_mark(text);
  const ObjScan scan = scan_obj(text, path);
  const Libraries libs = scan_libraries(scan, path, warnings);
  const ParsedObj obj = parse_with_tinyobj(scan.text, libs, path);
  warn_ignored(scan.ignored, warnings);
  warn_ignored(libs.ignored, warnings);
  check_vertices(obj.attrib, scan, path);
  check_usemtl(scan, obj.materials, path);

  Scene scene;
  scene.path = path;
  scene.materials = convert_materials(obj.materials, libs.entries, path);
  const std::size_t faces = count_faces(obj.shapes);
  if (faces == 0) throw InputError(path, 0, "OBJ has no faces (no `f` lines): nothing to light");
  if (faces != scan.face_lines.size())
    throw InputError(path, 0,
                     fmt::format("tinyobjloader read {} faces but the file has {} `f` "
                                 "lines",
                                 faces, scan.face_lines.size()));
  scene.obj_face_count = int(faces);
  // Tolerances scale with the scene, so the bounds come first: over the
  // vertices that faces use (an unused `v` far away must not coarsen them).
  const auto& v = obj.attrib.vertices;
  for (const auto& shape : obj.shapes)
    for (const auto& idx : shape.mesh.indices)
      if (idx.vertex_index >= 0 && std::size_t(idx.vertex_index) < v.size() / 3) {  // in size_t: no overflow
        const double* c = &v[3 * std::size_t(idx.vertex_index)];
        scene.bounds.extend(Vec3(c[0], c[1], c[2]));
      }
  FaceSink sink{scene, path, SceneTolerances::of(scene), options, warnings};
  add_faces(obj, scan, sink);
  if (scene.polygons.empty())
    throw InputError(path, 0, fmt::format("all {} faces have zero area: nothing to light", faces));
  scene.finalize(warnings);
  return scene;
}

}  // namespace penumbra
