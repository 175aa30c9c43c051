# bench/overlay: render.Overlay's renderer on 1024x1024 16-bit frames with 20 phase meshes of
# ~15,000 triangles, switching phase every frame (frame upload, mesh, ECG strip, read-back), in
# frames per second and p99 frame time, beside a plain textured-quad draw of the same frames
# (upload + quad + read-back) as the floor, in the same run.
if(TARGET cathflow_nodes_render AND TARGET cathflow_nodes_registration)
  find_package(OpenGL REQUIRED)
  add_executable(bench_overlay overlay_bench.cpp)
  target_link_libraries(bench_overlay PRIVATE cathflow::nodes_render cathflow::nodes_registration
    cathflow::core cathflow::warnings OpenGL::GL)
  target_include_directories(bench_overlay PRIVATE ${PROJECT_SOURCE_DIR})
  set_target_properties(bench_overlay PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin/bench)
endif()
