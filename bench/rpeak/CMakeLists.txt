# bench/rpeak: the streaming R-peak detector on MIT-BIH record 100 (30 min, 360 Hz): speed in
# times real time and accuracy against 100.atr, versus a vectorised NumPy/SciPy Pan-Tompkins
# (peer_pan_tompkins.py, Debian's python3) on the same samples, in the same run.
add_executable(bench_rpeak rpeak_bench.cpp)
target_link_libraries(bench_rpeak PRIVATE cathflow::nodes_devices cathflow::core cathflow::warnings)
target_include_directories(bench_rpeak PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(bench_rpeak PRIVATE
  CATHFLOW_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set_target_properties(bench_rpeak PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin/bench)
