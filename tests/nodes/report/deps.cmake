# Extra libraries of the report tests: they decode the PNGs the report writes.
find_package(OpenCV REQUIRED core imgcodecs)
set(CATHFLOW_TEST_LIBS ${OpenCV_LIBS})
