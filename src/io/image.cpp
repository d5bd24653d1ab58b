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
