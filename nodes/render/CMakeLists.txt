# cathflow::nodes_render — OpenGL overlay, offscreen output, viewers. The only node library that
# links OpenGL (with the editor). Every .cpp in this folder is part of the library.
# Offscreen nodes use EGL (surfaceless Mesa, no display needed); render.Window uses GLFW.
find_package(OpenGL REQUIRED COMPONENTS OpenGL EGL)
find_package(glfw3 REQUIRED)
find_package(OpenCV REQUIRED core imgproc imgcodecs videoio)
file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
cathflow_add_node_library(render SOURCES ${_src} PRIVATE_LIBS ${OpenCV_LIBS} OpenGL::GL OpenGL::EGL
  glfw PRIVATE_INCLUDES ${OpenCV_INCLUDE_DIRS})
