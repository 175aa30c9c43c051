# bench/serial_sections — Boissonnat serial-section reconstruction (meshing::serial_section_surface)
# of the phantom's LV, 12 slices x 20 phases, against VTK's vtkVoxelContoursToSurfaceFilter
# (Debian python3-vtk9) on the same contours.
find_package(TBB REQUIRED)
add_executable(bench_serial_sections serial_sections.cpp)
target_link_libraries(bench_serial_sections PRIVATE cathflow::nodes_all cathflow::warnings TBB::tbb)
target_compile_definitions(bench_serial_sections PRIVATE
  CATHFLOW_BENCH_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
