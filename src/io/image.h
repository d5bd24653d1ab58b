// Images: linear radiance in float RGB, written as EXR (linear) and PNG (sRGB).
#pragma once

#include <string>
#include <vector>

#include "geometry/color.h"

namespace penumbra {

struct Image {
  int width = 0, height = 0;
  std::vector<Rgb> pixels;  // row-major, top row first
  /// Key and value text written with the pixels: EXR string attributes and
  /// PNG tEXt chunks (keys of 1 to 79 Latin-1 characters).
  std::vector<std::pair<std::string, std::string>> metadata;
  Image() = default;
  Image(int w, int h) : width(w), height(h), pixels(std::size_t(w) * std::size_t(h)) {}
  Rgb& at(int x, int y) { return pixels[std::size_t(y) * std::size_t(width) + std::size_t(x)]; }
  const Rgb& at(int x, int y) const {
    return pixels[std::size_t(y) * std::size_t(width) + std::size_t(x)];
  }
};

/// The most pixels an image file may hold to be read: 2^28, a 16,384 x
/// 16,384 render (the largest camera size), 3 GiB of float RGB. A header
/// claiming more is refused before anything is allocated.
constexpr long long kMaxImagePixels = 1LL << 28;

/// Throws RunError naming `path` when the image is empty or its pixel count
/// does not match its size (checked before any output is written).
void check_image_shape(const std::string& path, const Image& image);

/// 32-bit float RGB EXR, ZIP compressed, written atomically. Throws RunError
/// on failure or when a pixel is NaN or Inf.
void write_exr(const std::string& path, const Image& image);
/// Reads the R, G, B channels of an EXR (any pixel type). Throws InputError.
Image read_exr(const std::string& path);

/// sRGB transfer of a linear value in [0, 1].
double linear_to_srgb(double v);
/// 8-bit sRGB of linear radiance × exposure, clamped.
unsigned char tonemap_channel(double radiance, double exposure);
/// Exposure that maps the 99th percentile of pixel luminance to 1 (1 for a black image).
double auto_exposure(const std::vector<Rgb>& radiance);

/// 8-bit sRGB PNG of the image × exposure, written atomically.
void write_png(const std::string& path, const Image& image, double exposure);
/// Reads a PNG (any bit depth, grey or colour; alpha dropped) as linear
/// values in [0, 1], undoing the sRGB transfer. Throws InputError.
Image read_png(const std::string& path);
/// read_png for a .png path (any case), read_exr otherwise.
Image read_image(const std::string& path);

/// Box-filtered image: each output pixel is the mean of a factor x factor
/// block (partial blocks at the right and bottom edges are averaged as they are).
Image downsample(const Image& image, int factor);

/// Mean relative error (relative L1): sum |a - b| / sum |b| over pixels and
/// channels. The image-comparison metric used throughout (README).
double mean_relative_error(const Image& a, const Image& reference);

/// The block of the lit scene whose mean differs most from the reference's:
/// both images box-filtered by `block`, each block's relative error
/// |lum(a) - lum(ref)| / lum(ref), over the blocks whose reference
/// luminance is at least `floor` times the reference's mean (dark blocks,
/// the background, are not judged). x, y: the block's pixel corner.
struct BlockError {
  double relative = 0;
  int x = -1, y = -1;
};
BlockError worst_block_error(const Image& a, const Image& reference, int block, double floor = 0.1);

/// False-colour map of the per-pixel relative difference of `a` from
/// `reference`, d = (lum(a) - lum(ref)) / max(lum(ref), 1e-3 mean lum(ref)):
/// black where they agree, a red ramp where `a` is brighter and a blue one
/// where it is darker, reaching full at |d| = full_scale; beyond it yellow
/// (brighter) or cyan (darker). Linear values: write it with exposure 1.
/// Throws RunError when the sizes differ.
Image relative_difference_image(const Image& a, const Image& reference, double full_scale);

}  // namespace penumbra
