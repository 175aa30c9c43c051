add_executable(bench_live_pipeline live_pipeline.cpp)
target_link_libraries(bench_live_pipeline PRIVATE cathflow::core cathflow::warnings)
