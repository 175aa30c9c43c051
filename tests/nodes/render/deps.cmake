find_package(OpenCV REQUIRED core imgproc imgcodecs videoio)
find_package(OpenGL REQUIRED)
set(CATHFLOW_TEST_LIBS ${OpenCV_LIBS} OpenGL::GL)
