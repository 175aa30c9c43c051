# cathflow::nodes_devices — ECG sources, R-peak detector, cardiac phase, frame grabber, tracking.
# Every .cpp in this folder is part of the library.
find_package(DCMTK REQUIRED)
find_package(OpenCV REQUIRED core imgproc videoio)
file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
cathflow_add_node_library(devices SOURCES ${_src} PRIVATE_LIBS DCMTK::DCMTK ${OpenCV_LIBS} rt
  PRIVATE_INCLUDES ${OpenCV_INCLUDE_DIRS})
