// libFuzzer harness: the OBJ reader (load_obj). The input is the OBJ; a fixed
// MTL beside it as scene.mtl defines the materials the seed scenes use.
#include "fuzz_common.h"
#include "scene/obj_loader.h"

namespace {

const char* kMtl =
    "newmtl white\nKd 0.7 0.7 0.7\n"
    "newmtl floor\nKd 0.6 0.6 0.6\n"
    "newmtl red\nKd 0.63 0.065 0.05\n"
    "newmtl green\nKd 0.14 0.45 0.091\n"
    "newmtl wood\nKd 0.5 0.3 0.1\n"
    "newmtl furnace\nKd 0.5 0.5 0.5\nKe 0.318 0.318 0.318\n"
    "newmtl light\nKd 0 0 0\nKe 15 15 15\n";

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const penumbra::fuzz::FuzzDir dir;
  static const std::string mtl = dir.write("scene.mtl", kMtl);
  const std::string obj = dir.write("scene.obj", {reinterpret_cast<const char*>(data), size});
  penumbra::fuzz::expect_clean(dir.file(""), [&] { penumbra::fuzz::check_scene(penumbra::load_obj(obj)); });
  return 0;
}
