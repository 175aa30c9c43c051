# Catch2 v2 tests, mirroring the tree. One executable per folder: tests/<path>/*_test.cpp
# becomes <path>_tests; *_gl_test.cpp files become <path>_gl_tests, run under Xvfb.
find_package(Catch2 2 REQUIRED)
include(Catch)
add_library(cathflow_catch_main STATIC support/catch_main.cpp support/test_support.cpp)
target_link_libraries(cathflow_catch_main PUBLIC Catch2::Catch2 cathflow::nodes_all)
target_include_directories(cathflow_catch_main PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(cathflow_catch_main PUBLIC
  CATHFLOW_SOURCE_DIR="${PROJECT_SOURCE_DIR}" CATHFLOW_BINARY_DIR="${PROJECT_BINARY_DIR}")

function(cathflow_add_folder_tests rel)
  string(REPLACE "/" "_" name "${rel}")
  file(GLOB _t CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${rel}/*_test.cpp)
  file(GLOB _gl CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${rel}/*_gl_test.cpp)
  file(GLOB _extra CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${rel}/*_support.cpp)
  if(_gl)
    list(REMOVE_ITEM _t ${_gl})
  endif()
  if(_t)
    cathflow_add_test(${name}_tests SOURCES ${_t} ${_extra} LIBS ${ARGN} LABELS ${name})
  endif()
  if(_gl)
    cathflow_add_test(${name}_gl_tests SOURCES ${_gl} ${_extra} LIBS ${ARGN} LABELS ${name} XVFB)
  endif()
endfunction()

cathflow_add_folder_tests(core/graph)
foreach(folder io segmentation meshing registration devices render report)
  if(TARGET cathflow_nodes_${folder} AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/nodes/${folder})
    # A folder may add libraries its tests need in tests/nodes/<folder>/deps.cmake by setting
    # CATHFLOW_TEST_LIBS (e.g. DCMTK::DCMTK after find_package(DCMTK)).
    set(CATHFLOW_TEST_LIBS "")
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/nodes/${folder}/deps.cmake)
      include(${CMAKE_CURRENT_SOURCE_DIR}/nodes/${folder}/deps.cmake)
    endif()
    cathflow_add_folder_tests(nodes/${folder} ${CATHFLOW_TEST_LIBS})
  endif()
endforeach()
# Tests of the saved graphs, the CLI tools and the editor: tests/<folder>/*_test.cpp.
foreach(extra graphs apps editor reliability)
  if(NOT CATHFLOW_HAVE_ALL_NODES)
    continue()  # a subset of node folders (CATHFLOW_NODE_FOLDERS): these need every node type
  endif()
  if(extra STREQUAL "editor" AND NOT TARGET cathflow-editor)
    continue()  # CATHFLOW_BUILD_EDITOR=OFF
  endif()
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${extra})
    set(CATHFLOW_TEST_LIBS "")
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${extra}/deps.cmake)
      include(${CMAKE_CURRENT_SOURCE_DIR}/${extra}/deps.cmake)
    endif()
    cathflow_add_folder_tests(${extra} ${CATHFLOW_TEST_LIBS})
  endif()
endforeach()
