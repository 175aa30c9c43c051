# cathflow::nodes_segmentation — threshold, morphology, components, B-spline snakes and their
# propagation, manual contours. Every .cpp in this folder is part of the library.
find_package(OpenCV REQUIRED core imgproc imgcodecs)
file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
cathflow_add_node_library(segmentation SOURCES ${_src} PRIVATE_LIBS ${OpenCV_LIBS}
  PRIVATE_INCLUDES ${OpenCV_INCLUDE_DIRS})
