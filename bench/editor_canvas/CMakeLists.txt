# bench/editor_canvas: frame time of the editor's canvas on a generated 500-node / 700-link
# graph, drawn by the real editor UI (run under Xvfb: see editor_canvas.cpp).
if(TARGET cathflow_editor_lib)
  add_executable(bench_editor_canvas editor_canvas.cpp)
  target_link_libraries(bench_editor_canvas PRIVATE cathflow_editor_lib cathflow::warnings)
endif()
