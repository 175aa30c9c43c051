# Sourced by the scripts in scripts/: every CMake option a build folder depends on, stated in one
# place, so that no script inherits what another one left in a folder's CMakeCache.txt (CMake keeps
# -D values in the cache: main-job.sh's tests-off build in build/ used to make test.sh build no
# tests at all, and ctest then "passed" with none).
#
# CATHFLOW_NODE_FOLDERS (environment): the node folders to build, ';'-separated; "all" (default)
# or "none" (core only: no editor, benchmarks or whole-pipeline tests). A subset is for quick work
# and for the README-order check (scripts/check-readme-order.sh); test.sh's test-count floors
# (scripts/expected-tests.txt) hold for "all" only.
all_node_folders="io;segmentation;meshing;registration;devices;render;report"
node_folders=${CATHFLOW_NODE_FOLDERS:-all}
case $node_folders in
  all) node_folders=$all_node_folders ;;
  none) node_folders="" ;;
esac
# Options every configuration states; each script adds its own on top.
common_options=(-G Ninja -DCATHFLOW_BUILD_FUZZ=OFF "-DCATHFLOW_NODE_FOLDERS=$node_folders")
# The release build in build/ that the README's test command runs: everything the tests need.
release_options=("${common_options[@]}" -DCMAKE_BUILD_TYPE=Release
  "-DCMAKE_CXX_FLAGS_RELEASE=-O3 -DNDEBUG" "-DCMAKE_C_FLAGS_RELEASE=-O3 -DNDEBUG"
  -DCATHFLOW_SANITIZE= -DCATHFLOW_BUILD_RENDER=ON -DCATHFLOW_BUILD_TESTS=ON
  -DCATHFLOW_BUILD_BENCH=ON -DCATHFLOW_BUILD_EXAMPLES=ON -DCATHFLOW_BUILD_EDITOR=ON)
# True when every node folder is built (test-count floors apply).
all_nodes() { [ "$node_folders" = "$all_node_folders" ]; }
