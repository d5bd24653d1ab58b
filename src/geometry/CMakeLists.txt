# Vectors, planes, frames, polygons, colours and the plain triangle Mesh.
penumbra_module(geometry ${CMAKE_CURRENT_SOURCE_DIR} DEPENDS util)
