# cathflow — a C++20 dataflow framework for image-guided cardiac catheterisation.
cmake_minimum_required(VERSION 3.25)
project(cathflow VERSION 0.1.0 LANGUAGES C CXX)

option(CATHFLOW_BUILD_TESTS "Build the Catch2 tests" ON)
option(CATHFLOW_BUILD_EDITOR "Build the ImGui editor (needs GLFW, OpenGL, Dear ImGui)" ON)
option(CATHFLOW_BUILD_BENCH "Build the benchmarks in bench/" ON)
option(CATHFLOW_BUILD_EXAMPLES "Build the examples in examples/" ON)
option(CATHFLOW_BUILD_RENDER "Build nodes/render (OpenGL)" ON)
set(CATHFLOW_SANITIZE "" CACHE STRING "Build with sanitizers: address (ASan+UBSan) or thread; empty for none")
option(CATHFLOW_BUILD_FUZZ "Build the libFuzzer targets in tests/fuzz (needs clang; see scripts/fuzz.sh)" OFF)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# Node libraries register their node types from static initialisers, so they are shared
# libraries (one registry in libcathflow_core.so) and executables link them without --as-needed.
set(BUILD_SHARED_LIBS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib)
include(GNUInstallDirs)
set(CMAKE_INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
set(CMAKE_BUILD_RPATH_USE_ORIGIN ON)

list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
include(CathflowHelpers)

find_package(Threads REQUIRED)
find_package(TBB REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)

# Warnings for our own code, as an interface target.
add_library(cathflow_warnings INTERFACE)
add_library(cathflow::warnings ALIAS cathflow_warnings)
set_target_properties(cathflow_warnings PROPERTIES EXPORT_NAME warnings)
target_compile_options(cathflow_warnings INTERFACE
  $<BUILD_INTERFACE:-Wall -Wextra -Wno-unused-parameter>)
install(TARGETS cathflow_warnings EXPORT cathflowTargets)

if(CATHFLOW_SANITIZE STREQUAL "address")
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
elseif(CATHFLOW_SANITIZE STREQUAL "thread")
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()

add_subdirectory(core)
# Node folders; each defines cathflow::nodes_<folder>.
set(CATHFLOW_ALL_NODE_FOLDERS "io;segmentation;meshing;registration;devices;render;report")
set(CATHFLOW_NODE_FOLDERS "${CATHFLOW_ALL_NODE_FOLDERS}" CACHE STRING
  "node folders to build (all by default; a subset speeds up work on one folder)")
foreach(folder ${CATHFLOW_NODE_FOLDERS})
  if(folder STREQUAL "render" AND NOT CATHFLOW_BUILD_RENDER)
    continue()
  endif()
  if(EXISTS ${PROJECT_SOURCE_DIR}/nodes/${folder}/CMakeLists.txt)
    add_subdirectory(nodes/${folder})
  endif()
endforeach()

# The editor, the benchmarks and the tests of the saved graphs, the CLI tools and reliability need
# every node folder; a subset build (CATHFLOW_NODE_FOLDERS) leaves them out and says so.
set(CATHFLOW_HAVE_ALL_NODES TRUE)
foreach(folder ${CATHFLOW_ALL_NODE_FOLDERS})
  if(NOT TARGET cathflow_nodes_${folder})
    set(CATHFLOW_HAVE_ALL_NODES FALSE)
  endif()
endforeach()
if(NOT CATHFLOW_HAVE_ALL_NODES)
  message(STATUS "cathflow: node folders '${CATHFLOW_NODE_FOLDERS}' (a subset): no editor, "
    "benchmarks or whole-pipeline tests")
endif()

# Every node library, linked so that their registrations run.
add_library(cathflow_nodes_all INTERFACE)
add_library(cathflow::nodes_all ALIAS cathflow_nodes_all)
set_target_properties(cathflow_nodes_all PROPERTIES EXPORT_NAME nodes_all)
target_link_options(cathflow_nodes_all INTERFACE "LINKER:--no-as-needed")
get_property(_node_libs GLOBAL PROPERTY CATHFLOW_NODE_LIBRARIES)
target_link_libraries(cathflow_nodes_all INTERFACE cathflow::core ${_node_libs})
install(TARGETS cathflow_nodes_all EXPORT cathflowTargets)

add_subdirectory(apps)
if(CATHFLOW_BUILD_EDITOR AND CATHFLOW_HAVE_ALL_NODES AND EXISTS ${PROJECT_SOURCE_DIR}/editor/CMakeLists.txt)
  add_subdirectory(editor)
endif()

if(CATHFLOW_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(CATHFLOW_BUILD_FUZZ)
  add_subdirectory(tests/fuzz ${PROJECT_BINARY_DIR}/fuzz)
endif()
if(CATHFLOW_BUILD_EXAMPLES)
  if(NOT CATHFLOW_BUILD_TESTS)
    enable_testing()
  endif()
  add_subdirectory(examples)
endif()
if(CATHFLOW_BUILD_BENCH AND CATHFLOW_HAVE_ALL_NODES)
  add_subdirectory(bench)
endif()

# Package export: find_package(cathflow) then link cathflow::core (or cathflow::nodes_all).
include(CMakePackageConfigHelpers)
install(EXPORT cathflowTargets NAMESPACE cathflow:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/cathflow)
configure_package_config_file(cmake/cathflowConfig.cmake.in
  ${PROJECT_BINARY_DIR}/cathflowConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/cathflow)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/cathflowConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/cathflowConfig.cmake ${PROJECT_BINARY_DIR}/cathflowConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/cathflow)
