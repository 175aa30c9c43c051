# cathflow::nodes_meshing — Delaunay surface (CGAL), marching cubes, decimation, contour filter,
# serial sections, metrics. Every .cpp in this folder is part of the library. CGAL translation
# units compile slowly: keep CGAL includes in few .cpp files, never in headers.
# CGAL's Garland–Heckbert simplification policies need Eigen (libeigen3-dev).
find_package(CGAL REQUIRED)
find_package(Eigen3 3.1 REQUIRED)
include(${CGAL_DIR}/CGAL_Eigen3_support.cmake)
find_package(OpenCV REQUIRED core imgproc)
file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
cathflow_add_node_library(meshing SOURCES ${_src}
  PRIVATE_LIBS CGAL::CGAL CGAL::Eigen3_support ${OpenCV_LIBS})
target_include_directories(cathflow_nodes_meshing SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
