# Cameras, rendering a lit mesh, the reference path tracer.
penumbra_module(render ${CMAKE_CURRENT_SOURCE_DIR} DEPENDS io scene visibility)
