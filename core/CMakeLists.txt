# cathflow::core — graph model, port types, JSON, validation, executor. Links neither OpenGL
# nor ImGui (the editor and nodes/render do).
# Every .cpp under core/ (math, types, graph, phantom, nodes) is part of the library.
file(GLOB_RECURSE _core_src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(cathflow_core ${_core_src})
add_library(cathflow::core ALIAS cathflow_core)
set_target_properties(cathflow_core PROPERTIES EXPORT_NAME core)
target_include_directories(cathflow_core PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/cathflow>)
target_link_libraries(cathflow_core PUBLIC TBB::tbb nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE cathflow::warnings)
# An installed sanitizer build needs the sanitizer's runtime in every program that links it
# (ASan must come first in the library list): the package passes the flags on.
if(CATHFLOW_SANITIZE STREQUAL "address")
  set(_cathflow_san -fsanitize=address,undefined)
elseif(CATHFLOW_SANITIZE STREQUAL "thread")
  set(_cathflow_san -fsanitize=thread)
endif()
if(_cathflow_san)
  target_compile_options(cathflow_core INTERFACE $<INSTALL_INTERFACE:${_cathflow_san}>)
  target_link_options(cathflow_core INTERFACE $<INSTALL_INTERFACE:${_cathflow_san}>)
endif()
install(TARGETS cathflow_core EXPORT cathflowTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/cathflow/core
  FILES_MATCHING PATTERN "*.hpp")
