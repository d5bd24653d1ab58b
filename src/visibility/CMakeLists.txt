# Ray visibility (Embree, firewalled in visibility.cpp), shaft culling and pair
# classification, the shared visibility estimate of the solvers.
penumbra_module(visibility ${CMAKE_CURRENT_SOURCE_DIR} DEPENDS scene
                PUBLIC_LIBS TBB::tbb PRIVATE_LIBS embree)
