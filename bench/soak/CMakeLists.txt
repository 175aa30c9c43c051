add_executable(bench_soak soak.cpp)
target_link_libraries(bench_soak PRIVATE cathflow::nodes_all cathflow::warnings)
