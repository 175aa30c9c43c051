# Extra libraries for nodes_devices_tests: the tests call the folder's reusable readers and
# algorithms (wfdb, qrs_detector, ecgsyn, cardiac_phase, ecg_record, xa_cine, xray_synthetic)
# directly, write test videos with OpenCV's VideoWriter and run an in-process OpenIGTLink server.
find_package(OpenCV REQUIRED core imgproc imgcodecs videoio)
find_package(OpenIGTLink REQUIRED PATHS /usr/lib/openigtlink)
if(NOT TARGET cathflow_devices_test_igtl)
  find_library(CATHFLOW_IGTL_TEST_LIB NAMES ${OpenIGTLink_LIBRARIES}
    PATHS ${OpenIGTLink_LIBRARY_DIRS} REQUIRED)
  add_library(cathflow_devices_test_igtl INTERFACE)
  target_include_directories(cathflow_devices_test_igtl SYSTEM INTERFACE ${OpenIGTLink_INCLUDE_DIRS})
  target_link_libraries(cathflow_devices_test_igtl INTERFACE ${CATHFLOW_IGTL_TEST_LIB})
endif()
set(CATHFLOW_TEST_LIBS cathflow::nodes_devices ${OpenCV_LIBS} cathflow_devices_test_igtl)
