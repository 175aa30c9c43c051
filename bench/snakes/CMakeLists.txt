# bench/snakes: accuracy and speed of the B-spline snakes (unenhanced phantom and RVSC p09)
# against scikit-image's active_contour from the same starts. Needs DCMTK for the RVSC images.
find_package(DCMTK REQUIRED)
add_executable(bench_snakes snakes_bench.cpp)
target_link_libraries(bench_snakes PRIVATE cathflow::nodes_segmentation cathflow::core DCMTK::DCMTK cathflow::warnings)
target_include_directories(bench_snakes PRIVATE ${PROJECT_SOURCE_DIR}/tests/nodes/segmentation)
target_compile_definitions(bench_snakes PRIVATE CATHFLOW_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set_target_properties(bench_snakes PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin/bench)
