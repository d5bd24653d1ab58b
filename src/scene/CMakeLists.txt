# The parsed scene: OBJ/MTL loading and validation, materials, lights, cameras.
penumbra_module(scene ${CMAKE_CURRENT_SOURCE_DIR} DEPENDS geometry util
                PRIVATE_LIBS tinyobjloader::tinyobjloader_double nlohmann_json::nlohmann_json)
