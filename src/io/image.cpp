#include <algorithm>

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

}  // namespace penumbra
