# cathflow::nodes_registration — coordinate frames, calibration, C-arm projection, fiducial
# correction. Every .cpp in this folder is part of the library.
find_package(OpenCV REQUIRED core calib3d)
find_package(DCMTK REQUIRED)
file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
cathflow_add_node_library(registration SOURCES ${_src} PRIVATE_LIBS ${OpenCV_LIBS} DCMTK::DCMTK)
# SYSTEM: OpenCV 4.6's headers warn under C++20 (enum arithmetic); they are not our code.
target_include_directories(cathflow_nodes_registration SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
