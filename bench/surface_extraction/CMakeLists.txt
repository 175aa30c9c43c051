# bench/surface_extraction — Delaunay surface extraction vs marching cubes (+ decimation) on the
# phantom's LV blood pool, with VTK (Debian python3-vtk9) as the marching-cubes peer.
add_executable(bench_surface_extraction surface_extraction.cpp)
target_link_libraries(bench_surface_extraction PRIVATE cathflow::nodes_all cathflow::warnings)
target_compile_definitions(bench_surface_extraction PRIVATE
  CATHFLOW_BENCH_DIR="${CMAKE_CURRENT_SOURCE_DIR}" CATHFLOW_SOURCE_DIR_BENCH="${PROJECT_SOURCE_DIR}")
