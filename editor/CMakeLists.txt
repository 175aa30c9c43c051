# The ImGui editor: cathflow_editor_lib (everything but main(), so tests and the benchmark link
# the real UI code) and the cathflow-editor executable. GLFW + OpenGL 3 + Dear ImGui 1.86 from
# Debian; libimgui.a already contains the GLFW and OpenGL3 backends (TOOLCHAIN.md).
find_package(glfw3 REQUIRED)
find_package(OpenGL REQUIRED)
find_package(PkgConfig REQUIRED)
find_package(CLI11 REQUIRED)
pkg_check_modules(IMGUI REQUIRED imgui)

add_library(cathflow_editor_lib STATIC
  app.cpp canvas.cpp document.cpp file_browser.cpp panels.cpp run_controller.cpp script.cpp
  viewers.cpp)
target_include_directories(cathflow_editor_lib PUBLIC ${PROJECT_SOURCE_DIR} ${IMGUI_INCLUDE_DIRS})
target_link_directories(cathflow_editor_lib PUBLIC ${IMGUI_LIBRARY_DIRS})
target_link_libraries(cathflow_editor_lib
  PUBLIC cathflow::nodes_all ${IMGUI_LIBRARIES} glfw OpenGL::GL ${CMAKE_DL_LIBS} Threads::Threads
  PRIVATE cathflow::warnings)

add_executable(cathflow-editor main.cpp)
# editor.Tap registers itself from viewers.cpp, which app.cpp always pulls in.
target_link_libraries(cathflow-editor PRIVATE cathflow_editor_lib CLI11::CLI11 cathflow::warnings)
install(TARGETS cathflow-editor RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
