# Discontinuity and uniform meshing, exact direct light by backprojection: the
# only module that includes CGAL (a private dependency; its headers trade plain data).
penumbra_module(meshing ${CMAKE_CURRENT_SOURCE_DIR} DEPENDS radiosity PRIVATE_LIBS CGAL::CGAL)
target_include_directories(penumbra_meshing PUBLIC ${PROJECT_SOURCE_DIR})
