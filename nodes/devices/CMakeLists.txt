# cathflow::nodes_devices — ECG sources, R-peak detector, cardiac phase, frame grabber, video
# capture, synthetic fluoroscopy, tracking (files and OpenIGTLink).
# Every .cpp in this folder is part of the library.
find_package(DCMTK REQUIRED)
find_package(OpenCV REQUIRED core imgproc videoio)
find_package(OpenIGTLink REQUIRED PATHS /usr/lib/openigtlink)
find_library(CATHFLOW_IGTL_LIB NAMES ${OpenIGTLink_LIBRARIES} PATHS ${OpenIGTLink_LIBRARY_DIRS}
  REQUIRED)
file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
cathflow_add_node_library(devices SOURCES ${_src}
  PRIVATE_LIBS DCMTK::DCMTK ${OpenCV_LIBS} ${CATHFLOW_IGTL_LIB} rt
  PRIVATE_INCLUDES ${OpenCV_INCLUDE_DIRS} ${OpenIGTLink_INCLUDE_DIRS})
# Extra libraries for nodes_devices_tests: the tests call the folder's reusable readers and
# algorithms (wfdb, qrs_detector, ecgsyn, cardiac_phase, ecg_record, xa_cine) directly.
set(CATHFLOW_TEST_LIBS cathflow::nodes_devices)
