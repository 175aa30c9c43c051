# Extra libraries of the segmentation tests: DCMTK reads the real RVSC images in
# snake_rvsc_test.cpp (tests/nodes/segmentation/snake_rvsc.hpp).
find_package(DCMTK REQUIRED)
set(CATHFLOW_TEST_LIBS DCMTK::DCMTK)
