# The penumbra executable: command-line parsing (CLI11) over the pipeline.
file(GLOB PENUMBRA_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(penumbra ${PENUMBRA_CLI_SOURCES})
target_compile_options(penumbra PRIVATE ${PENUMBRA_WARNINGS})
target_link_libraries(penumbra PRIVATE penumbra_pipeline CLI11::CLI11 nlohmann_json::nlohmann_json)
penumbra_check_includes(cli "cli;util;geometry;scene;visibility;radiosity;meshing;io;render;pipeline"
                        ${PENUMBRA_CLI_SOURCES})
# build/penumbra, where the scripts and the README expect it.
set_target_properties(penumbra PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
