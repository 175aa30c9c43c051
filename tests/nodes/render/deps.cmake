find_package(OpenCV REQUIRED core imgcodecs)
set(CATHFLOW_TEST_LIBS ${OpenCV_LIBS})
