// libFuzzer harness: the image readers (read_exr through OpenEXR, read_png
// through libpng), which `compare` calls on its two images. The same bytes
// are read as an EXR and as a PNG. An image that loads must have the size
// its pixels say, within the readers' limit, with every pixel finite.
#include <cstring>

#include "fuzz_common.h"
#include "io/image.h"

namespace {

using penumbra::fuzz::expect;

void check_image(const penumbra::Image& image) {
  expect(image.width >= 1 && image.height >= 1, "image without pixels");
  expect((long long)image.width * image.height <= penumbra::kMaxImagePixels, "image beyond the pixel limit");
  expect(image.pixels.size() == std::size_t(image.width) * std::size_t(image.height), "pixel count off its size");
  for (const penumbra::Rgb& c : image.pixels) expect(penumbra::fuzz::finite(c), "pixel not finite");
}

std::uint32_t u32(const std::uint8_t* p, bool big_endian) {
  return big_endian ? std::uint32_t(p[0]) << 24 | std::uint32_t(p[1]) << 16 | std::uint32_t(p[2]) << 8 | p[3]
                    : std::uint32_t(p[3]) << 24 | std::uint32_t(p[2]) << 16 | std::uint32_t(p[1]) << 8 | p[0];
}

/// The pixel count a PNG's IHDR or an EXR's dataWindow claims (the largest,
/// when a header repeats it: OpenEXR keeps the last), or 0. Inputs claiming
/// more than 2^16 (256 x 256) are skipped: the readers take them through the
/// same code with bigger buffers (up to their limit, kMaxImagePixels), and
/// filling and checking those under the sanitizers held the harness to about
/// a hundred runs a second (a repeated window of 25 M pixels took 19 s).
double claimed_pixels(const std::uint8_t* data, std::size_t size) {
  if (size >= 24 && std::memcmp(data + 12, "IHDR", 4) == 0) return double(u32(data + 16, true)) * u32(data + 20, true);
  static const char key[] = "dataWindow\0box2i";
  double most = 0;
  for (const std::uint8_t* at = data; (at = std::search(at, data + size, key, key + sizeof key)) != data + size; ++at) {
    if (std::size_t(data + size - at) < sizeof key + 4 + 16) break;
    const std::uint8_t* box = at + sizeof key + 4;
    const auto coord = [&](int k) { return double(std::int32_t(u32(box + 4 * k, false))); };
    most = std::max(most, (coord(2) - coord(0) + 1) * (coord(3) - coord(1) + 1));
  }
  return most;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const penumbra::fuzz::FuzzDir dir;
  if (claimed_pixels(data, size) > double(1 << 16)) return 0;
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  for (const char* name : {"image.exr", "image.png"}) {
    const std::string path = dir.write(name, bytes);
    penumbra::fuzz::expect_clean(path, [&] { check_image(penumbra::read_image(path)); });
  }
  return 0;
}
