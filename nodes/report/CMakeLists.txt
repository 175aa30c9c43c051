# cathflow::nodes_report — the procedure report (report.json, report.html, PNG plots).
# Every .cpp in this folder is part of the library.
find_package(OpenCV REQUIRED core imgproc imgcodecs)
file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
cathflow_add_node_library(report SOURCES ${_src} PRIVATE_LIBS ${OpenCV_LIBS}
  PRIVATE_INCLUDES ${OpenCV_INCLUDE_DIRS})
