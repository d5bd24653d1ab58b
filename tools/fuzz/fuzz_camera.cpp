// libFuzzer harness: the camera JSON reader (parse_camera, which load_camera
// calls on the file's text). A camera that parses must give finite, unit
// rays across the whole image.
#include "fuzz_common.h"
#include "render/camera.h"
#include "scene/camera.h"

namespace {

using penumbra::fuzz::expect;

void check_camera(const penumbra::CameraSpec& c) {
  using penumbra::fuzz::finite;
  expect(finite(c.eye) && finite(c.look_at) && finite(c.up), "camera vectors not finite");
  expect(std::isfinite(c.fov_y_deg) && c.fov_y_deg > 0 && c.fov_y_deg < 180, "fov out of (0, 180)");
  expect(c.width >= 1 && c.width <= 16384 && c.height >= 1 && c.height <= 16384, "image size out of range");
  const penumbra::PinholeCamera cam(c, c.width, c.height);
  for (double x : {0.0, 0.5 * c.width, double(c.width)})
    for (double y : {0.0, 0.5 * c.height, double(c.height)}) {
      const penumbra::Ray r = cam.ray(x, y);
      expect(finite(r.origin) && finite(r.direction) && std::abs(length(r.direction) - 1) < 1e-9,
             "camera ray not finite or not unit");
    }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const bool quiet = (penumbra::set_log_level(penumbra::LogLevel::error), true);
  (void)quiet;
  const std::string text(reinterpret_cast<const char*>(data), size);
  penumbra::fuzz::expect_clean("fuzz.camera.json",
                               [&] { check_camera(penumbra::parse_camera(text, "fuzz.camera.json")); });
  return 0;
}
