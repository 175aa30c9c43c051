# Examples are programs that CI runs (CTest checks what they print).
add_executable(example_build_and_run build_and_run.cpp)
target_link_libraries(example_build_and_run PRIVATE cathflow::nodes_all cathflow::warnings)
add_test(NAME example_build_and_run COMMAND example_build_and_run)
set_tests_properties(example_build_and_run PROPERTIES
  PASS_REGULAR_EXPRESSION "sum of 3x\\+2x over 0\\.\\.99 = 24750"
  LABELS examples)

# Another CMake project finds the installed package and links cathflow::core.
add_test(NAME example_find_package
  COMMAND ${CMAKE_COMMAND}
    -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DBINARY_DIR=${PROJECT_BINARY_DIR}
    -DWORK_DIR=${PROJECT_BINARY_DIR}/example-find-package
    -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer.cmake)
set_tests_properties(example_find_package PROPERTIES LABELS examples TIMEOUT 300
  PASS_REGULAR_EXPRESSION "consumer: ran 5 messages")
