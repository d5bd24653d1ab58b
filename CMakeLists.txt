cmake_minimum_required(VERSION 3.25)
project(penumbra VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(PENUMBRA_BUILD_TESTS "Build the GoogleTest suites" ON)
option(PENUMBRA_BUILD_BENCHMARKS "Build the Google Benchmark target" ON)
option(PENUMBRA_FUZZ "Build the libFuzzer harnesses of tools/fuzz/ (clang only; tools/fuzz.sh)" OFF)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

# Order matters: CGAL appends its own Find modules to CMAKE_MODULE_PATH, so
# everything that has a CONFIG package is found first (CGAL's FindOpenMesh fails).
find_package(TBB CONFIG REQUIRED)
find_package(embree 3 REQUIRED)
find_package(OpenMesh CONFIG REQUIRED)
find_package(OpenEXR 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(tinyobjloader REQUIRED)
find_package(PNG REQUIRED)
find_package(fmt REQUIRED)
set(CGAL_DO_NOT_WARN_ABOUT_CMAKE_BUILD_TYPE TRUE)
find_package(CGAL REQUIRED)

set(PENUMBRA_WARNINGS -Wall -Wextra -Wpedantic -Wdouble-promotion -Wfloat-conversion)

# --- the modules ----------------------------------------------------------------
# One folder, one static library. Each folder's CMakeLists.txt names the
# modules it may use; the link lines follow that order and
# penumbra_check_includes refuses, at configure time, a source that includes
# a header of a module outside its dependencies:
#
#   util <- geometry <- scene <- visibility <- radiosity <- meshing <- pipeline <- cli
#   io (geometry, util) and render (io, scene, visibility) beside.
set(PENUMBRA_MODULES util geometry scene visibility radiosity meshing io render pipeline)

# penumbra_module(NAME DIR DEPENDS m... [PRIVATE_LIBS lib...] [PUBLIC_LIBS lib...])
# makes penumbra_NAME from DIR/*.cpp, linking the modules it depends on.
function(penumbra_module name dir)
  cmake_parse_arguments(M "" "" "DEPENDS;PRIVATE_LIBS;PUBLIC_LIBS" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS ${dir}/*.cpp)
  add_library(penumbra_${name} STATIC ${sources})
  target_compile_options(penumbra_${name} PRIVATE ${PENUMBRA_WARNINGS})
  set(allowed ${name})
  foreach(dep ${M_DEPENDS})
    target_link_libraries(penumbra_${name} PUBLIC penumbra_${dep})
    get_property(closure GLOBAL PROPERTY PENUMBRA_CLOSURE_${dep})
    list(APPEND allowed ${closure})
  endforeach()
  list(REMOVE_DUPLICATES allowed)
  set_property(GLOBAL PROPERTY PENUMBRA_CLOSURE_${name} ${allowed})
  target_link_libraries(penumbra_${name} PUBLIC ${M_PUBLIC_LIBS} PRIVATE ${M_PRIVATE_LIBS})
  file(GLOB headers ${dir}/*.h)
  penumbra_check_includes(${name} "${allowed}" ${sources} ${headers})
endfunction()

# Fails the configure step when one of `files` includes "M/..." for a module
# M that is not in `allowed`.
function(penumbra_check_includes name allowed)
  foreach(f ${ARGN})
    file(STRINGS ${f} lines REGEX "^#include \"[a-z]+/")
    foreach(line ${lines})
      string(REGEX REPLACE "^#include \"([a-z]+)/.*" "\\1" used "${line}")
      if(used IN_LIST PENUMBRA_MODULES AND NOT used IN_LIST allowed)
        message(FATAL_ERROR "${f}: includes a header of module '${used}', which penumbra_${name} "
                            "does not depend on (it may use: ${allowed})")
      endif()
    endforeach()
  endforeach()
endfunction()

add_subdirectory(src/util)
add_subdirectory(src/geometry)
add_subdirectory(src/scene)
add_subdirectory(src/visibility)
add_subdirectory(src/radiosity)
add_subdirectory(meshing)
add_subdirectory(src/io)
add_subdirectory(src/render)
add_subdirectory(src/pipeline)
add_subdirectory(src/cli)

# --- tests ------------------------------------------------------------------------
if(PENUMBRA_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  file(GLOB_RECURSE PENUMBRA_TEST_SOURCES CONFIGURE_DEPENDS
    ${CMAKE_SOURCE_DIR}/tests/*.cpp)
  add_executable(penumbra_tests ${PENUMBRA_TEST_SOURCES})
  target_include_directories(penumbra_tests PRIVATE ${CMAKE_SOURCE_DIR}/tests)
  target_compile_options(penumbra_tests PRIVATE ${PENUMBRA_WARNINGS})
  target_compile_definitions(penumbra_tests PRIVATE
    PENUMBRA_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    PENUMBRA_EXE="$<TARGET_FILE:penumbra>")
  target_link_libraries(penumbra_tests PRIVATE penumbra_pipeline
                        GTest::gtest_main OpenMeshCore OpenEXR::OpenEXR
                        nlohmann_json::nlohmann_json)
  add_dependencies(penumbra_tests penumbra)
  # OpenMesh is the independent PLY reader of the interop test; its
  # Property.hh trips -Wmaybe-uninitialized in GCC 12 at -O1 and above.
  set_source_files_properties(${CMAKE_SOURCE_DIR}/tests/test_ply_openmesh.cpp PROPERTIES
    COMPILE_OPTIONS -Wno-maybe-uninitialized)
  gtest_discover_tests(penumbra_tests DISCOVERY_MODE PRE_TEST
                       WORKING_DIRECTORY ${CMAKE_BINARY_DIR} PROPERTIES TIMEOUT 900)
  # The glTF validator and the browser walkthrough (Node and Chromium; exit 77 without them).
  add_test(NAME walkthrough
           COMMAND bash ${CMAKE_SOURCE_DIR}/tests/viewer/walkthrough_test.sh $<TARGET_FILE:penumbra>
                   ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/walkthrough)
  set_tests_properties(walkthrough PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600)
  # The Blender bridge, headless (exit 77 without Blender).
  add_test(NAME blender_bridge
           COMMAND bash ${CMAKE_SOURCE_DIR}/tests/blender/bridge_test.sh $<TARGET_FILE:penumbra>
                   ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/blender_bridge)
  set_tests_properties(blender_bridge PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600)
endif()

# --- benchmarks --------------------------------------------------------------------
if(PENUMBRA_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  file(GLOB PENUMBRA_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tools/bench/*.cpp)
  if(PENUMBRA_BENCH_SOURCES)
    add_executable(penumbra_bench ${PENUMBRA_BENCH_SOURCES})
    target_compile_definitions(penumbra_bench PRIVATE PENUMBRA_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
    # The scenes built in code share tests/support/scene_builder.h (header only).
    target_include_directories(penumbra_bench PRIVATE ${CMAKE_SOURCE_DIR}/tests)
    target_link_libraries(penumbra_bench PRIVATE penumbra_pipeline
                          benchmark::benchmark)
  endif()
endif()

# --- fuzz targets: libFuzzer + ASan + UBSan on the input readers (tools/fuzz.sh) ----
if(PENUMBRA_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "PENUMBRA_FUZZ needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
  endif()
  set(PENUMBRA_SANITIZE -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  # The readers and what they call, instrumented; tinyobjloader compiled in.
  add_library(penumbra_fuzz_inputs STATIC
    src/scene/obj_loader.cpp src/scene/camera.cpp src/scene/scene.cpp src/scene/coplanar.cpp src/geometry/polygon.cpp
    src/geometry/box_tree.cpp
    src/geometry/vec.cpp src/geometry/mesh.cpp src/util/log.cpp src/util/text_file.cpp src/render/camera.cpp
    src/io/ply.cpp src/io/gltf.cpp src/io/png.cpp src/io/exr.cpp src/io/image.cpp src/io/atomic_file.cpp
    tools/fuzz/tinyobj_impl.cpp)
  target_include_directories(penumbra_fuzz_inputs PUBLIC ${CMAKE_SOURCE_DIR}/src)
  target_compile_definitions(penumbra_fuzz_inputs PUBLIC TINYOBJLOADER_USE_DOUBLE
                             PENUMBRA_VERSION="${PROJECT_VERSION}")
  target_compile_options(penumbra_fuzz_inputs PUBLIC ${PENUMBRA_SANITIZE} -fsanitize=fuzzer-no-link)
  target_link_libraries(penumbra_fuzz_inputs PUBLIC fmt::fmt nlohmann_json::nlohmann_json OpenEXR::OpenEXR PNG::PNG)
  file(GLOB PENUMBRA_FUZZ_HARNESSES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tools/fuzz/fuzz_*.cpp)
  foreach(harness ${PENUMBRA_FUZZ_HARNESSES})
    get_filename_component(name ${harness} NAME_WE)
    add_executable(${name} ${harness})
    target_compile_options(${name} PRIVATE ${PENUMBRA_WARNINGS})
    target_link_options(${name} PRIVATE -fsanitize=fuzzer ${PENUMBRA_SANITIZE})
    target_link_libraries(${name} PRIVATE penumbra_fuzz_inputs)
  endforeach()
endif()
