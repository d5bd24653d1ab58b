// libFuzzer harness: the lit-mesh PLY reader (read_ply, which `render LIT.ply`
// and `error` call). A mesh that loads must be one the renderer can shade.
#include "fuzz_lit_mesh.h"
#include "io/ply.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return penumbra::fuzz::read_lit_mesh_bytes(data, size, "lit.ply", [](const std::string& p) { return penumbra::read_ply(p); });
}
