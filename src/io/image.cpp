#include <algorithm>
#include <cmath>
#include <string>

#include "io/image.h"
#include "util/error.h"

namespace penumbra {

void check_image_shape(const std::string& path, const Image& image) {
  if (image.width <= 0 || image.height <= 0)
    throw RunError(path + ": cannot write an empty image (" + std::to_string(image.width) + "x" +
                   std::to_string(image.height) + ")");
  if (image.pixels.size() != std::size_t(image.width) * std::size_t(image.height))
    throw RunError(path + ": image has " + std::to_string(image.pixels.size()) + " pixels, expected " +
                   std::to_string(image.width) + "x" + std::to_string(image.height));
}

BlockError worst_block_error(const Image& a, const Image& reference, int block, double floor) {
  const Image da = downsample(a, block), db = downsample(reference, block);
  if (da.pixels.size() != db.pixels.size()) throw RunError("worst_block_error: image sizes differ");
  double mean = 0;
  for (const Rgb& p : db.pixels) mean += double(p.luminance());
  mean /= double(std::max<std::size_t>(1, db.pixels.size()));
  BlockError worst;
  for (int y = 0; y < db.height; ++y)
    for (int x = 0; x < db.width; ++x) {
      const double ref = double(db.at(x, y).luminance());
      if (!(ref > 0) || ref < floor * mean) continue;
      const double e = std::abs(double(da.at(x, y).luminance()) - ref) / ref;
      if (e > worst.relative || worst.x < 0) worst = {e, x * block, y * block};
    }
  return worst;
}

Image downsample(const Image& image, int factor) {
  factor = std::max(1, factor);
  const int w = (image.width + factor - 1) / factor, h = (image.height + factor - 1) / factor;
  Image out(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      RgbD sum;
      int n = 0;
      for (int yy = y * factor; yy < std::min(image.height, (y + 1) * factor); ++yy)
        for (int xx = x * factor; xx < std::min(image.width, (x + 1) * factor); ++xx, ++n)
          sum += to_double(image.at(xx, yy));
      out.at(x, y) = to_float(sum / double(n));
    }
  return out;
}

Image relative_difference_image(const Image& a, const Image& reference, double full_scale) {
  if (a.width != reference.width || a.height != reference.height || a.pixels.size() != reference.pixels.size())
    throw RunError("relative_difference_image: image sizes differ (" + std::to_string(a.width) + "x" +
                   std::to_string(a.height) + " vs " + std::to_string(reference.width) + "x" +
                   std::to_string(reference.height) + ")");
  double mean = 0;
  for (const Rgb& c : reference.pixels) mean += std::max(0.0, double(c.luminance()));
  mean /= double(std::max<std::size_t>(1, reference.pixels.size()));
  // The floor keeps black reference pixels (background) from dividing by 0.
  const double floor = std::max(1e-3 * mean, 1e-30);
  Image out(a.width, a.height);
  for (std::size_t i = 0; i < a.pixels.size(); ++i) {
    const double la = double(a.pixels[i].luminance()), lb = double(reference.pixels[i].luminance());
    const double d = (la - lb) / std::max(lb, floor) / full_scale;
    const float t = float(std::min(std::abs(d), 1.0));
    const bool over = std::abs(d) > 1;
    out.pixels[i] = d >= 0 ? Rgb(t, over ? 1.0f : 0.0f, 0) : Rgb(0, over ? 1.0f : 0.0f, t);
  }
  return out;
}

}  // namespace penumbra
