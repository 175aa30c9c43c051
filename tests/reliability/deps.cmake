# Libraries the reliability tests link besides the nodes: OpenCV's video reader (the video
# disk-fault test counts the frames of the videos the CLI wrote).
find_package(OpenCV REQUIRED core videoio)
set(CATHFLOW_TEST_LIBS ${OpenCV_LIBS})
