# bench/registration_tre: end-to-end 2-D target registration error of a simulated XMR procedure
# (phantom LV surface, known C-arm geometry, tracking noise on the table and C-arm poses), and
# the projection checked against OpenCV's cv::projectPoints (the peer) on the same points.
find_package(OpenCV REQUIRED core calib3d)
add_executable(bench_registration_tre registration_tre.cpp)
target_link_libraries(bench_registration_tre PRIVATE cathflow::nodes_registration cathflow::core
  cathflow::warnings ${OpenCV_LIBS})
target_include_directories(bench_registration_tre PRIVATE ${PROJECT_SOURCE_DIR})
target_include_directories(bench_registration_tre SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
set_target_properties(bench_registration_tre PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin/bench)
