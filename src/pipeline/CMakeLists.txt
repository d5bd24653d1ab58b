# The stages strung together, shared by the CLI, the tests and the benchmarks.
penumbra_module(pipeline ${CMAKE_CURRENT_SOURCE_DIR} DEPENDS meshing render io
                PRIVATE_LIBS nlohmann_json::nlohmann_json OpenMeshCore OpenMeshTools)
