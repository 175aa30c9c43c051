# Helpers shared by every folder's CMakeLists.txt.
#
# cathflow_add_node_library(<folder> SOURCES ... [LIBS ...] [PRIVATE_LIBS ...] [PRIVATE_INCLUDES ...])
#   defines target cathflow_nodes_<folder> with alias cathflow::nodes_<folder>, linked to
#   cathflow::core, installed and exported, and added to cathflow::nodes_all.
function(cathflow_add_node_library folder)
  cmake_parse_arguments(A "" "" "SOURCES;LIBS;PRIVATE_LIBS;PRIVATE_INCLUDES" ${ARGN})
  set(t cathflow_nodes_${folder})
  if(NOT A_SOURCES)
    message(STATUS "nodes/${folder}: no sources yet, no library")
    return()
  endif()
  add_library(${t} ${A_SOURCES})
  add_library(cathflow::nodes_${folder} ALIAS ${t})
  target_link_libraries(${t} PUBLIC cathflow::core ${A_LIBS} PRIVATE cathflow::warnings ${A_PRIVATE_LIBS})
  if(A_PRIVATE_INCLUDES)
    target_include_directories(${t} PRIVATE ${A_PRIVATE_INCLUDES})
  endif()
  set_target_properties(${t} PROPERTIES OUTPUT_NAME cathflow_nodes_${folder} EXPORT_NAME nodes_${folder})
  install(TARGETS ${t} EXPORT cathflowTargets
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  set_property(GLOBAL APPEND PROPERTY CATHFLOW_NODE_LIBRARIES cathflow::nodes_${folder})
endfunction()

# cathflow_add_test(<name> SOURCES ... [LIBS ...] [LABELS ...] [XVFB])
#   a Catch2 executable in build/bin/tests, each TEST_CASE registered with CTest.
#   XVFB: run the whole executable under xvfb-run as one CTest test (GL and editor tests).
function(cathflow_add_test name)
  cmake_parse_arguments(A "XVFB" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${A_SOURCES})
  target_link_libraries(${name} PRIVATE cathflow_catch_main cathflow::warnings ${A_LIBS})
  target_compile_definitions(${name} PRIVATE
    CATHFLOW_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    CATHFLOW_BINARY_DIR="${PROJECT_BINARY_DIR}")
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin/tests)
  if(A_XVFB)
    add_test(NAME ${name} COMMAND xvfb-run -a -s "-screen 0 1280x1024x24" $<TARGET_FILE:${name}>)
    set_tests_properties(${name} PROPERTIES LABELS "gl;${A_LABELS}")
  else()
    catch_discover_tests(${name} PROPERTIES LABELS "${A_LABELS}")
  endif()
endfunction()
