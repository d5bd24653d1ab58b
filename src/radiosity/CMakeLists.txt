# Exact form factors, direct light, and the radiosity solvers.
penumbra_module(radiosity ${CMAKE_CURRENT_SOURCE_DIR} DEPENDS visibility)
