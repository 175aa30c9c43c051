# Libraries the reliability tests link besides the nodes: OpenCV's video reader (the video
# disk-fault test counts the frames of the videos the CLI wrote).
find_package(OpenCV REQUIRED core videoio)
set(CATHFLOW_TEST_LIBS ${OpenCV_LIBS})
# The tracking-lost test runs an in-process OpenIGTLink server (as tests/nodes/devices does; the
# interface target is shared when that folder made it first).
find_package(OpenIGTLink REQUIRED PATHS /usr/lib/openigtlink)
if(NOT TARGET cathflow_devices_test_igtl)
  find_library(CATHFLOW_IGTL_TEST_LIB NAMES ${OpenIGTLink_LIBRARIES}
    PATHS ${OpenIGTLink_LIBRARY_DIRS} REQUIRED)
  add_library(cathflow_devices_test_igtl INTERFACE)
  target_include_directories(cathflow_devices_test_igtl SYSTEM INTERFACE ${OpenIGTLink_INCLUDE_DIRS})
  target_link_libraries(cathflow_devices_test_igtl INTERFACE ${CATHFLOW_IGTL_TEST_LIB})
endif()
list(APPEND CATHFLOW_TEST_LIBS cathflow_devices_test_igtl)
