// libFuzzer harness: the glTF reader (read_gltf, which `render LIT.glb` calls;
// binary or JSON, told apart by the magic). A mesh that loads must be one the
// renderer can shade.
#include "fuzz_lit_mesh.h"
#include "io/gltf.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return penumbra::fuzz::read_lit_mesh_bytes(data, size, "lit.gltf",
                                             [](const std::string& p) { return penumbra::read_gltf(p); });
}
