# bench/real_lv: graphs/plan.json on every study under ../shared/data/dicom/sunnybrook against the
# experts' LV contours (EDV, ESV, EF, Dice per contoured image), and the LV/RV overlap on RVSC p09.
add_executable(bench_real_lv real_lv_bench.cpp)
target_link_libraries(bench_real_lv PRIVATE cathflow::nodes_all cathflow::warnings)
target_include_directories(bench_real_lv PRIVATE ${PROJECT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/tests)
target_compile_definitions(bench_real_lv PRIVATE CATHFLOW_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  CATHFLOW_BINARY_DIR="${PROJECT_BINARY_DIR}")
set_target_properties(bench_real_lv PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin/bench)
