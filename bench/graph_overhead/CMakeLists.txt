add_executable(bench_graph_overhead graph_overhead.cpp)
target_link_libraries(bench_graph_overhead PRIVATE cathflow::core cathflow::warnings)
