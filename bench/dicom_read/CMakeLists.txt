# bench/dicom_read: reading + assembling the default phantom (240 DICOM files) with cathflow's
# DCMTK reader versus dcm2niix converting the same folder, in the same run.
add_executable(bench_dicom_read dicom_read_bench.cpp)
target_link_libraries(bench_dicom_read PRIVATE cathflow::nodes_io cathflow::core cathflow::warnings)
target_include_directories(bench_dicom_read PRIVATE ${PROJECT_SOURCE_DIR})
set_target_properties(bench_dicom_read PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin/bench)
