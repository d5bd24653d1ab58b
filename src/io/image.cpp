#include <algorithm>

#include "io/image.h"

namespace penumbra {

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
