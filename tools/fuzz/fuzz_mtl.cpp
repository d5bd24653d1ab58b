// libFuzzer harness: the MTL reader. The loader reads the MTL that the OBJ's
// mtllib names, so the input is written as scene.mtl beside a fixed OBJ (a
// light over a floor); its faces use the first material the input defines,
// so that material's Kd and Ke go all the way into the scene.
#include <sstream>

#include "fuzz_common.h"
#include "scene/obj_loader.h"

namespace {

/// The first `newmtl NAME` of the input, as a usemtl would name it.
std::string first_material(const std::string& mtl) {
  std::istringstream in(mtl);
  for (std::string line; std::getline(in, line);) {
    std::istringstream words(line);
    std::string key, name;
    if (words >> key >> name && key == "newmtl") return name;
  }
  return "";
}

std::string obj_using(const std::string& material) {
  const std::string use = material.empty() ? "" : "usemtl " + material + "\n";
  return "mtllib scene.mtl\n"
         "v 0 0 0\nv 1 0 0\nv 1 0 1\nv 0 0 1\n"
         "v 0.3 1 0.3\nv 0.7 1 0.3\nv 0.7 1 0.7\nv 0.3 1 0.7\n" +
         use + "f 1 4 3 2\nf 5 6 7 8\n";
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const penumbra::fuzz::FuzzDir dir;
  const std::string text(reinterpret_cast<const char*>(data), size);
  dir.write("scene.mtl", text);
  const std::string obj = dir.write("scene.obj", obj_using(first_material(text)));
  penumbra::fuzz::expect_clean(dir.file(""), [&] { penumbra::fuzz::check_scene(penumbra::load_obj(obj)); });
  return 0;
}
