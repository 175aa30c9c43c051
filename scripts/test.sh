#!/usr/bin/env bash
# Installs the packages, builds everything and runs every test (the README's test command), then
# the reliability stages. CI (.ci/run, a fresh clone on 2 cores, no ccache) runs the default ones.
# Every ctest call runs with --no-tests=error and its count is checked: a stage that ran fewer
# tests than its floor in scripts/expected-tests.txt fails (each stage prints "ran N tests").
# Every build folder is configured with all the options it depends on (scripts/options.sh), so
# the result never depends on what another script (main-job.sh) left in a CMake cache.
# Stages (CATHFLOW_CI_STAGES, default "release readme fuzz"; .ci/sanitizers, CI's second job, runs
# "asan-full tsan": the sanitizer builds take about as long again and .ci/run must stay well under
# 30 minutes — figures in docs/developer-guide.md):
#   release    Release build in build/, the whole test suite.
#   readme     the README's two commands in the README's order in a temporary clone of HEAD
#              (scripts/check-readme-order.sh: core and io only, the main job cut to a tiny graph), and
#              the test stage there must run as many tests as build/ has for the same folders.
#   fuzz       the libFuzzer targets of tests/fuzz, 60 s each, two at a time (scripts/fuzz.sh).
#   asan-full  ASan + UBSan (gcc, -O1 -g1; no benches) in build-asan-full/: every node folder, the
#              editor and the examples, the WHOLE suite (the OpenGL ones under Xvfb; Mesa is not
#              instrumented). Suppressions: scripts/lsan.supp and scripts/ubsan.supp, third-party
#              code only. Speed and memory bounds are only reported there (CATHFLOW_REQUIRE_TIMING
#              in tests/support/timing.hpp); everything else is checked as in release.
#   asan       the same for a quick look: node folders io, devices and registration, their tests
#              and core's.
#   tsan       ThreadSanitizer (gcc, RelWithDebInfo) in build-tsan-ci/ (core + io + devices +
#              registration): the executor (batch and live), live-run, stop, on_error, frame-ring,
#              live cardiac phase and record/replay tests. libtbb is not instrumented: in TSan
#              builds its memory entry points use the intercepted malloc
#              (core/sys/tsan_tbb_memory.cpp), the executor and sys::parallel_for annotate the
#              hand-offs to TBB, and scripts/tsan.supp holds only TBB-internal entries.
# Every stage runs even when an earlier one failed; the exit status is non-zero when the build,
# the format check or any test of any stage failed. Each stage's time is printed at the end.
# Env: CATHFLOW_TEST_JOBS (ctest jobs, 2), CATHFLOW_CI_STAGES, CATHFLOW_FUZZ_SECONDS (60),
#      CATHFLOW_JOBS (build jobs, nproc).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
source scripts/options.sh
stages=${CATHFLOW_CI_STAGES:-release readme fuzz}
failed=()
jobs=${CATHFLOW_TEST_JOBS:-2}
t_start=$(date +%s)
timing=()
stage_done() { timing+=("$1: $(( $(date +%s) - $2 )) s"); }
# Runs a stage's command; a failure is recorded and the next stages still run.
run() {
  local name=$1
  shift
  if ! "$@"; then
    echo "== test.sh: stage '$name' FAILED"
    failed+=("$name")
  fi
}
has() { [[ " $stages " == *" $1 "* ]]; }
# The least number of tests a stage must run (scripts/expected-tests.txt; for a full build only).
floor() {
  local f
  f=$(awk -v s="$1" '$1 == s { print $2 }' scripts/expected-tests.txt)
  echo "${f:-1}"
}
counts=()
# ctest_stage NAME FLOOR [env VAR=... ...] -- CTEST_ARGS...: runs ctest (no tests = error), prints
# and checks how many tests ran.
ctest_stage() {
  local name=$1 min=$2
  shift 2
  local envs=()
  while [ "$1" != "--" ]; do envs+=("$1"); shift; done
  shift
  local log
  log=$(mktemp)
  local rc=0
  env "${envs[@]}" ctest --no-tests=error "$@" 2>&1 | tee "$log" || rc=$?
  local n
  n=$(sed -n 's/.* tests\{0,1\} failed out of \([0-9][0-9]*\).*/\1/p' "$log" | tail -1)
  rm -f "$log"
  n=${n:-0}
  counts+=("$name: $n tests (floor $min)")
  echo "== test.sh: stage '$name' ran $n tests (at least $min expected)"
  if [ "$n" -lt "$min" ]; then
    echo "== test.sh: stage '$name' ran $n tests, fewer than the $min expected (scripts/expected-tests.txt)"
    return 1
  fi
  return "$rc"
}
# The fuzz stage: every target of scripts/fuzz.sh must have run.
fuzz_stage() {
  local log rc=0 n min
  log=$(mktemp)
  ./scripts/fuzz.sh "${CATHFLOW_FUZZ_SECONDS:-60}" 2>&1 | tee "$log" || rc=$?
  n=$(grep -c '^== fuzz .* for [0-9]*s' "$log" || true)
  rm -f "$log"
  min=$(floor fuzz)
  counts+=("fuzz: $n targets (floor $min)")
  echo "== test.sh: stage 'fuzz' ran $n targets (at least $min expected)"
  [ "$n" -ge "$min" ] || { echo "== test.sh: stage 'fuzz' ran fewer targets than expected"; return 1; }
  return "$rc"
}
# The floor of a stage whose build has every node folder; 1 for a subset build.
full_floor() { if all_nodes; then floor "$1"; else echo 1; fi; }

t=$(date +%s)
./scripts/install-deps.sh
./scripts/check-format.sh
stage_done "deps+format" "$t"

if has release; then
  t=$(date +%s)
  run "release build" ./scripts/build.sh
  run "release tests" ctest_stage release "$(full_floor release)" -- --test-dir build \
    --output-on-failure -j "$jobs" --timeout 900
  stage_done "release build+tests" "$t"
fi

if has readme; then
  t=$(date +%s)
  run "readme order" ./scripts/check-readme-order.sh
  stage_done "readme order (temporary clone, core + io)" "$t"
fi

# Sanitizer runtime options. ASan: leaks on, stop at the first report; UBSan: stop at the first
# report (the build also has -fno-sanitize-recover), with suppressions only for third-party code.
asan_env=(
  "ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:strict_string_checks=1:detect_stack_use_after_return=1"
  "LSAN_OPTIONS=suppressions=$root/scripts/lsan.supp:print_suppressions=0"
  "UBSAN_OPTIONS=suppressions=$root/scripts/ubsan.supp:print_stacktrace=1:halt_on_error=1:print_suppressions=0"
  # OpenCV's gphoto2 backend, probed when a camera index is opened, leaks in libgphoto2's USB port
  # driver (libusb_get_device_list), a dlclose()d module LSan cannot name: see lsan.supp.
  "OPENCV_VIDEOIO_PRIORITY_GPHOTO2=0"
)
sanitizer_flags=(-DCMAKE_BUILD_TYPE=Release "-DCMAKE_CXX_FLAGS_RELEASE=-O1 -g1 -DNDEBUG"
  "-DCMAKE_C_FLAGS_RELEASE=-O1 -g1 -DNDEBUG" -DCATHFLOW_BUILD_BENCH=OFF -DCATHFLOW_BUILD_TESTS=ON
  -DCATHFLOW_BUILD_FUZZ=OFF)

if has asan; then
  t=$(date +%s)
  run "asan configure" cmake -S . -B build-asan -G Ninja "${sanitizer_flags[@]}" \
    -DCATHFLOW_SANITIZE=address "-DCATHFLOW_NODE_FOLDERS=io;devices;registration" \
    -DCATHFLOW_BUILD_RENDER=OFF -DCATHFLOW_BUILD_EXAMPLES=OFF -DCATHFLOW_BUILD_EDITOR=OFF
  run "asan build" cmake --build build-asan -j "${CATHFLOW_JOBS:-$(nproc)}" --target cathflow \
    core_graph_tests nodes_io_tests nodes_devices_tests nodes_registration_tests
  stage_done "asan build (core, io, devices, registration)" "$t"
  t=$(date +%s)
  run "asan tests" ctest_stage asan "$(floor asan)" "${asan_env[@]}" -- --test-dir build-asan \
    --output-on-failure -j "$jobs" --timeout 1800 \
    -L 'core_graph|nodes_io|nodes_devices|nodes_registration'
  stage_done "asan tests" "$t"
fi

if has asan-full; then
  t=$(date +%s)
  run "asan-full configure" cmake -S . -B build-asan-full -G Ninja "${sanitizer_flags[@]}" \
    -DCATHFLOW_SANITIZE=address -DCATHFLOW_BUILD_EXAMPLES=ON -DCATHFLOW_BUILD_EDITOR=ON \
    -DCATHFLOW_BUILD_RENDER=ON "-DCATHFLOW_NODE_FOLDERS=$node_folders"
  run "asan-full build" cmake --build build-asan-full -j "${CATHFLOW_JOBS:-$(nproc)}"
  stage_done "asan-full build" "$t"
  t=$(date +%s)
  run "asan-full tests" ctest_stage asan-full "$(full_floor asan-full)" "${asan_env[@]}" -- \
    --test-dir build-asan-full --output-on-failure -j "$jobs" --timeout 3600
  stage_done "asan-full tests" "$t"
fi

tsan_tests='live|Live|stop|on_error|diamond|chain|fan-out|drop_oldest|realtime|simulated|stale|frame ring|FrameGrabberShm|record|replay|Recorder|Replayer'
if has tsan; then
  t=$(date +%s)
  run "tsan configure" cmake -S . -B build-tsan-ci -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCATHFLOW_SANITIZE=thread "-DCATHFLOW_NODE_FOLDERS=io;devices;registration" \
    -DCATHFLOW_BUILD_RENDER=OFF -DCATHFLOW_BUILD_TESTS=ON -DCATHFLOW_BUILD_FUZZ=OFF \
    -DCATHFLOW_BUILD_BENCH=OFF -DCATHFLOW_BUILD_EXAMPLES=OFF -DCATHFLOW_BUILD_EDITOR=OFF
  run "tsan build" cmake --build build-tsan-ci -j "${CATHFLOW_JOBS:-$(nproc)}" \
    --target cathflow core_graph_tests nodes_devices_tests nodes_io_tests
  stage_done "tsan build" "$t"
  t=$(date +%s)
  # Every core test (the executor, batch and live; the CLI's run, stop and signals), and the live
  # tests of io and devices: frame ring (cross-process seqlock), live cardiac phase, tracking,
  # record/replay.
  tsan_env="TSAN_OPTIONS=suppressions=$root/scripts/tsan.supp:halt_on_error=1:second_deadlock_stack=1"
  run "tsan tests (core)" ctest_stage tsan-core "$(floor tsan-core)" "$tsan_env" -- \
    --test-dir build-tsan-ci --output-on-failure -j "$jobs" --timeout 1800 -L core_graph
  run "tsan tests (io, devices)" ctest_stage tsan-live "$(floor tsan-live)" "$tsan_env" -- \
    --test-dir build-tsan-ci --output-on-failure -j "$jobs" --timeout 1800 -R "$tsan_tests" \
    -L 'nodes_devices|nodes_io'
  stage_done "tsan tests" "$t"
fi

if has fuzz; then
  t=$(date +%s)
  run "fuzz" fuzz_stage
  stage_done "fuzz (build + 6 targets)" "$t"
fi

if [ ${#counts[@]} -gt 0 ]; then
  echo "== test.sh test counts:"
  printf '   %s\n' "${counts[@]}"
fi
echo "== test.sh stage times:"
printf '   %s\n' "${timing[@]}"
echo "   total: $(( $(date +%s) - t_start )) s"
if [ ${#failed[@]} -gt 0 ]; then
  echo "== test.sh: FAILED stages: ${failed[*]}"
  exit 1
fi
echo "== test.sh: all stages passed"
