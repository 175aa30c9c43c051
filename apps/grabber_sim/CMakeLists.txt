# apps/grabber_sim: cathflow-grabber-sim, a stand-in for a frame-grabber driver that plays frames
# into the shared-memory frame ring (nodes/devices/frame_ring.hpp) at a given rate.
if(NOT TARGET cathflow::nodes_devices)
  message(STATUS "cathflow-grabber-sim: skipped (nodes/devices is not in CATHFLOW_NODE_FOLDERS)")
  return()
endif()
find_package(OpenCV REQUIRED core imgproc imgcodecs videoio)
find_package(CLI11 REQUIRED)
add_executable(cathflow-grabber-sim main.cpp)
target_link_libraries(cathflow-grabber-sim PRIVATE cathflow::nodes_devices cathflow::core
  CLI11::CLI11 cathflow::warnings ${OpenCV_LIBS})
target_include_directories(cathflow-grabber-sim PRIVATE ${PROJECT_SOURCE_DIR})
target_include_directories(cathflow-grabber-sim SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
install(TARGETS cathflow-grabber-sim RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
