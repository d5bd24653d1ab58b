# Lit-mesh PLY and glTF, EXR and PNG images, atomic outputs.
penumbra_module(io ${CMAKE_CURRENT_SOURCE_DIR} DEPENDS geometry util
                PRIVATE_LIBS OpenEXR::OpenEXR PNG::PNG nlohmann_json::nlohmann_json)
