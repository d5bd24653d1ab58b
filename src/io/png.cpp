// sRGB tone mapping, 8-bit PNG output (libpng) and the image-comparison metric.
#include <png.h>

#include <algorithm>
#include <charconv>
#include <cerrno>
#include <cmath>
#include <csetjmp>
#include <cstdint>
#include <cstdio>
#include <cstring>

#include "io/atomic_file.h"
#include "io/image.h"
#include "util/error.h"
#include "util/path.h"
#include "util/text_file.h"

namespace penumbra {

double linear_to_srgb(double v) {
  if (!(v > 0)) return 0;  // also NaN
  if (v >= 1) return 1;
  return v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1 / 2.4) - 0.055;
}

double srgb_to_linear(double v) { return v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4); }

unsigned char tonemap_channel(double radiance, double exposure) {
  return static_cast<unsigned char>(std::lround(255 * linear_to_srgb(radiance * exposure)));
}

/// Nearest-rank 99th percentile of the finite luminances. When fewer than 1 %
/// of the pixels are lit the percentile is 0; the brightest pixel is used then,
/// so a small light on black still gets exposed.
double auto_exposure(const std::vector<Rgb>& radiance) {
  std::vector<double> lum;
  lum.reserve(radiance.size());
  for (const Rgb& c : radiance)
    if (c.finite()) lum.push_back(std::max(0.0, double(c.luminance())));
  if (lum.empty()) return 1;
  const std::size_t k = std::size_t(std::ceil(0.99 * double(lum.size()))) - 1;
  std::nth_element(lum.begin(), lum.begin() + std::ptrdiff_t(k), lum.end());
  double level = lum[k];
  if (!(level > 0)) level = *std::max_element(lum.begin(), lum.end());
  return level > 0 ? 1 / level : 1;
}

namespace {

struct PngError {
  std::jmp_buf jump;
  char message[256] = "";
};

void on_png_error(png_structp png, png_const_charp message) {
  auto* err = static_cast<PngError*>(png_get_error_ptr(png));
  std::snprintf(err->message, sizeof err->message, "%s", message);
  std::longjmp(err->jump, 1);
}

void on_png_warning(png_structp, png_const_charp) {}

/// Encodes `rgb` (3 bytes per pixel, rows top first) into `file`. Returns an
/// empty string on success. Only trivially destructible locals live here,
/// because libpng reports errors with longjmp.
std::string encode_png(FILE* file, int width, int height, const unsigned char* rgb, png_text* text, int texts) {
  PngError err;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &err, on_png_error, on_png_warning);
  if (!png) return "out of memory";
  png_infop info = png_create_info_struct(png);
  if (!info) {
    png_destroy_write_struct(&png, nullptr);
    return "out of memory";
  }
  if (setjmp(err.jump)) {
    png_destroy_write_struct(&png, &info);
    return err.message;
  }
  png_init_io(png, file);
  png_set_IHDR(png, info, png_uint_32(width), png_uint_32(height), 8, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_set_sRGB_gAMA_and_cHRM(png, info, PNG_sRGB_INTENT_PERCEPTUAL);
  if (texts > 0) png_set_text(png, info, text, texts);
  png_write_info(png, info);
  for (int y = 0; y < height; ++y) png_write_row(png, rgb + std::size_t(y) * std::size_t(width) * 3);
  png_write_end(png, info);
  png_destroy_write_struct(&png, &info);
  return {};
}

/// tEXt chunks for the image's metadata and the exposure its bytes carry.
/// The strings must outlive the chunks.
std::vector<png_text> text_chunks(const std::vector<std::pair<std::string, std::string>>& metadata) {
  std::vector<png_text> out;
  for (const auto& [key, value] : metadata) {
    png_text t{};
    t.compression = PNG_TEXT_COMPRESSION_NONE;
    t.key = const_cast<char*>(key.c_str());
    t.text = const_cast<char*>(value.c_str());
    t.text_length = value.size();
    out.push_back(t);
  }
  return out;
}

void write_png_file(const std::string& path, const std::string& tmp, const Image& image,
                    const std::vector<unsigned char>& rgb, std::vector<png_text>& text) {
  FILE* file = std::fopen(tmp.c_str(), "wb");
  if (!file) throw RunError(path + ": cannot open " + tmp + ": " + std::strerror(errno));
  std::string error = encode_png(file, image.width, image.height, rgb.data(), text.data(), int(text.size()));
  // A full disk shows up as a stream error or a failing fclose, not in libpng.
  if (error.empty() && (std::fflush(file) != 0 || std::ferror(file))) error = std::strerror(errno);
  if (std::fclose(file) != 0 && error.empty()) error = std::strerror(errno);
  if (!error.empty()) throw RunError(path + ": PNG write failed: " + error);
}


}  // namespace

void write_png(const std::string& path, const Image& image, double exposure) {
  check_image_shape(path, image);
  std::vector<unsigned char> rgb(image.pixels.size() * 3);
  for (std::size_t i = 0; i < image.pixels.size(); ++i)
    for (int c = 0; c < 3; ++c) rgb[3 * i + std::size_t(c)] = tonemap_channel(image.pixels[i][c], exposure);
  auto metadata = image.metadata;
  char shortest[32];
  metadata.emplace_back("penumbra:exposure",
                        std::string(shortest, std::to_chars(shortest, shortest + sizeof shortest, exposure).ptr));
  std::vector<png_text> text = text_chunks(metadata);
  write_atomically(path, [&](const std::string& tmp) { write_png_file(path, tmp, image, rgb, text); });
}

/// Every chunk after the signature must fit in the file: libpng allocates a
/// chunk's claimed length before it reads it (a 725-byte file whose tEXt
/// chunk claimed 1.9 GB took 5 s and 1.9 GB to refuse). A file without the
/// signature is left to libpng to name.
void check_png_chunks(const std::string& path, const std::string& bytes) {
  static const char kSignature[] = "\x89PNG\r\n\x1a\n";
  if (bytes.compare(0, 8, kSignature, 8) != 0) return;
  for (std::size_t at = 8; at + 8 <= bytes.size();) {
    std::uint32_t length = 0;  // big-endian
    for (std::size_t k = 0; k < 4; ++k) length = length << 8 | static_cast<unsigned char>(bytes[at + k]);
    const std::string type = bytes.substr(at + 4, 4);
    const std::size_t left = bytes.size() - at - 8;
    if (std::uint64_t(length) + 4 > left)
      throw InputError(path, 0, "PNG chunk '" + type + "' at byte " + std::to_string(at) + " claims " +
                                    std::to_string(length) + " bytes; the file has " + std::to_string(left) +
                                    " left: it is truncated or corrupt");
    if (type == "IEND") return;
    at += 12 + length;
  }
}

Image read_png(const std::string& path) {
  std::string bytes, why;
  if (!read_text_file(path, &bytes, &why)) throw InputError(path, 0, why);
  check_png_chunks(path, bytes);
  png_image png{};
  png.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_memory(&png, bytes.data(), bytes.size()))
    throw InputError(path, 0, std::string("not a readable PNG: ") + png.message);
  // libpng's own size macro computes in 32 bits: a header of a million by a
  // million pixels (libpng's default limit) would wrap it and overrun the
  // buffer. The size is checked, and the buffer sized, in 64 bits.
  if (std::int64_t(png.width) * std::int64_t(png.height) > kMaxImagePixels) {
    const std::string size = std::to_string(png.width) + "x" + std::to_string(png.height);
    png_image_free(&png);
    throw InputError(path, 0, "unsupported image size " + size);
  }
  png.format = PNG_FORMAT_RGB;
  std::vector<unsigned char> rgb(std::size_t(png.width) * std::size_t(png.height) * 3);
  if (!png_image_finish_read(&png, nullptr, rgb.data(), 0, nullptr)) {
    png_image_free(&png);
    throw InputError(path, 0, std::string("broken PNG: ") + png.message);
  }
  double linear[256];
  for (int i = 0; i < 256; ++i) linear[i] = srgb_to_linear(i / 255.0);
  Image image(int(png.width), int(png.height));
  for (std::size_t i = 0; i < image.pixels.size(); ++i)
    image.pixels[i] = Rgb(float(linear[rgb[3 * i]]), float(linear[rgb[3 * i + 1]]), float(linear[rgb[3 * i + 2]]));
  return image;
}

Image read_image(const std::string& path) {
  return lower_extension(path) == ".png" ? read_png(path) : read_exr(path);
}

/// Relative L1 error. When the reference is all zero the result is 0 if `a`
/// is too and +inf otherwise.
double mean_relative_error(const Image& a, const Image& reference) {
  if (a.width != reference.width || a.height != reference.height ||
      a.pixels.size() != reference.pixels.size())
    throw RunError("mean_relative_error: image sizes differ (" + std::to_string(a.width) + "x" +
                   std::to_string(a.height) + " vs " + std::to_string(reference.width) + "x" +
                   std::to_string(reference.height) + ")");
  double diff = 0, norm = 0;
  for (std::size_t i = 0; i < a.pixels.size(); ++i) {
    for (int c = 0; c < 3; ++c) {
      diff += std::abs(double(a.pixels[i][c]) - double(reference.pixels[i][c]));
      norm += std::abs(double(reference.pixels[i][c]));
    }
  }
  if (norm == 0) return diff == 0 ? 0 : HUGE_VAL;
  return diff / norm;
}

}  // namespace penumbra
