# libFuzzer targets (clang only): tests/fuzz/<target>/<target>_fuzz.cpp, each built with
# -fsanitize=fuzzer,address,undefined against its own instrumented copy of the sources it fuzzes
# (the core as an object library, plus the node folder's algorithm files — not the node
# libraries, so nothing else has to be built with clang). Configured by CATHFLOW_BUILD_FUZZ=ON;
# scripts/fuzz.sh builds the `fuzzers` target and runs each for N seconds.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "CATHFLOW_BUILD_FUZZ needs clang (libFuzzer): configure with "
    "-DCMAKE_CXX_COMPILER=clang++-14 -DCMAKE_C_COMPILER=clang-14 (found ${CMAKE_CXX_COMPILER_ID})")
endif()
set(_fuzz_flags -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
  -fno-omit-frame-pointer -g)
file(GLOB_RECURSE _fuzz_core_src CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/core/*.cpp)
# Object library: every core object is linked, so the built-in node registrations run (the
# graph validator sees the core node types).
add_library(cathflow_fuzz_core OBJECT ${_fuzz_core_src})
target_include_directories(cathflow_fuzz_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cathflow_fuzz_core PUBLIC TBB::tbb nlohmann_json::nlohmann_json Threads::Threads)
target_compile_options(cathflow_fuzz_core PUBLIC ${_fuzz_flags})
target_link_options(cathflow_fuzz_core PUBLIC -fsanitize=fuzzer,address,undefined)

add_custom_target(fuzzers)
function(cathflow_add_fuzzer name)
  cmake_parse_arguments(A "" "" "SOURCES;LIBS;INCLUDES" ${ARGN})
  add_executable(${name}_fuzz ${CMAKE_CURRENT_SOURCE_DIR}/${name}/${name}_fuzz.cpp ${A_SOURCES})
  target_link_libraries(${name}_fuzz PRIVATE cathflow_fuzz_core ${A_LIBS})
  if(A_INCLUDES)
    target_include_directories(${name}_fuzz PRIVATE ${A_INCLUDES})
  endif()
  set_target_properties(${name}_fuzz PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin/fuzz)
  add_dependencies(fuzzers ${name}_fuzz)
endfunction()

set(_n ${PROJECT_SOURCE_DIR}/nodes)
find_package(DCMTK REQUIRED)
find_package(ZLIB REQUIRED)
cathflow_add_fuzzer(graph)
cathflow_add_fuzzer(calibration SOURCES ${_n}/registration/calibration.cpp ${_n}/registration/carm.cpp)
cathflow_add_fuzzer(wfdb SOURCES ${_n}/devices/wfdb.cpp)
cathflow_add_fuzzer(frame_ring SOURCES ${_n}/devices/frame_ring.cpp LIBS rt)
cathflow_add_fuzzer(session SOURCES ${_n}/io/session.cpp LIBS ZLIB::ZLIB)
cathflow_add_fuzzer(dicom SOURCES ${_n}/io/dicom_series.cpp ${_n}/io/dicom_codecs.cpp
  LIBS DCMTK::DCMTK)
