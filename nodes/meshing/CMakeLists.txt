# cathflow::nodes_meshing — Delaunay surface (CGAL), marching cubes, decimation, contour filter,
# serial sections, metrics. Every .cpp in this folder is part of the library. CGAL translation
# units compile slowly: keep CGAL includes in few .cpp files, never in headers.
find_package(CGAL REQUIRED)
find_package(OpenCV REQUIRED core imgproc)
file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
cathflow_add_node_library(meshing SOURCES ${_src} PRIVATE_LIBS CGAL::CGAL ${OpenCV_LIBS}
  PRIVATE_INCLUDES ${OpenCV_INCLUDE_DIRS})
