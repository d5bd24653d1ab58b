# Logging, progress, typed errors, seeded random numbers, whole-file reading.
penumbra_module(util ${CMAKE_CURRENT_SOURCE_DIR} PUBLIC_LIBS fmt::fmt)
target_include_directories(penumbra_util PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_compile_definitions(penumbra_util PUBLIC PENUMBRA_VERSION="${PROJECT_VERSION}")
