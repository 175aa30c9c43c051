# The `cathflow` command line: every .cpp in apps/cathflow/ is part of it (subcommands register
# themselves, see apps/cathflow/cli.hpp). Other small tools live in apps/<tool>/ with their own
# CMakeLists.txt.
find_package(CLI11 REQUIRED)
file(GLOB _cli_src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cathflow/*.cpp)
add_executable(cathflow ${_cli_src})
target_link_libraries(cathflow PRIVATE cathflow::nodes_all CLI11::CLI11 cathflow::warnings)
target_include_directories(cathflow PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
# dicom-info suggests an LV seed when nodes/segmentation is built (CATHFLOW_NODE_FOLDERS).
if(TARGET cathflow_nodes_segmentation)
  target_compile_definitions(cathflow PRIVATE CATHFLOW_HAVE_NODES_SEGMENTATION=1)
else()
  target_compile_definitions(cathflow PRIVATE CATHFLOW_HAVE_NODES_SEGMENTATION=0)
endif()
install(TARGETS cathflow RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
file(GLOB _tool_dirs LIST_DIRECTORIES true CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(d ${_tool_dirs})
  if(IS_DIRECTORY ${d} AND EXISTS ${d}/CMakeLists.txt)
    add_subdirectory(${d})
  endif()
endforeach()
