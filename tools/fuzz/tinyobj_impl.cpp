// tinyobjloader's implementation compiled into the fuzz targets, so that the
// sanitizers and libFuzzer's coverage see inside it. It is the same header
// the packaged libtinyobjloader_double is built from (TINYOBJLOADER_USE_DOUBLE
// as that target defines it), so what fails here fails in the product.
#define TINYOBJLOADER_IMPLEMENTATION
#include <tiny_obj_loader.h>
