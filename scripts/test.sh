#!/usr/bin/env bash
# Installs the packages, builds everything and runs every test (the README's test command), then
# the reliability stages. CI (.ci/run, a fresh clone on 2 cores, no ccache) runs the default ones.
# Stages (CATHFLOW_CI_STAGES, default "release fuzz"; .ci/sanitizers, CI's second job, runs
# "asan-full tsan": the sanitizer builds take about as long again and .ci/run must stay well under
# 30 minutes — figures in docs/developer-guide.md):
#   release    Release build in build/, the whole test suite.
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
stages=${CATHFLOW_CI_STAGES:-release fuzz}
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

t=$(date +%s)
./scripts/install-deps.sh
./scripts/check-format.sh
stage_done "deps+format" "$t"

if has release; then
  t=$(date +%s)
  run "release build" ./scripts/build.sh
  run "release tests" ctest --test-dir build --output-on-failure -j "$jobs" --timeout 900
  stage_done "release build+tests" "$t"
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
  "-DCMAKE_C_FLAGS_RELEASE=-O1 -g1 -DNDEBUG" -DCATHFLOW_BUILD_BENCH=OFF)

if has asan; then
  t=$(date +%s)
  run "asan configure" cmake -S . -B build-asan -G Ninja "${sanitizer_flags[@]}" \
    -DCATHFLOW_SANITIZE=address "-DCATHFLOW_NODE_FOLDERS=io;devices;registration" \
    -DCATHFLOW_BUILD_RENDER=OFF -DCATHFLOW_BUILD_EXAMPLES=OFF -DCATHFLOW_BUILD_EDITOR=OFF
  run "asan build" cmake --build build-asan -j "${CATHFLOW_JOBS:-$(nproc)}" --target cathflow \
    core_graph_tests nodes_io_tests nodes_devices_tests nodes_registration_tests
  stage_done "asan build (core, io, devices, registration)" "$t"
  t=$(date +%s)
  run "asan tests" env "${asan_env[@]}" ctest --test-dir build-asan --output-on-failure \
    -j "$jobs" --timeout 1800 -L 'core_graph|nodes_io|nodes_devices|nodes_registration'
  stage_done "asan tests" "$t"
fi

if has asan-full; then
  t=$(date +%s)
  run "asan-full configure" cmake -S . -B build-asan-full -G Ninja "${sanitizer_flags[@]}" \
    -DCATHFLOW_SANITIZE=address -DCATHFLOW_BUILD_EXAMPLES=ON -DCATHFLOW_BUILD_EDITOR=ON
  run "asan-full build" cmake --build build-asan-full -j "${CATHFLOW_JOBS:-$(nproc)}"
  stage_done "asan-full build" "$t"
  t=$(date +%s)
  run "asan-full tests" env "${asan_env[@]}" ctest --test-dir build-asan-full \
    --output-on-failure -j "$jobs" --timeout 3600
  stage_done "asan-full tests" "$t"
fi

tsan_tests='live|Live|stop|on_error|diamond|chain|fan-out|drop_oldest|realtime|simulated|stale|frame ring|FrameGrabberShm|record|replay|Recorder|Replayer'
if has tsan; then
  t=$(date +%s)
  run "tsan configure" cmake -S . -B build-tsan-ci -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCATHFLOW_SANITIZE=thread "-DCATHFLOW_NODE_FOLDERS=io;devices;registration" \
    -DCATHFLOW_BUILD_RENDER=OFF \
    -DCATHFLOW_BUILD_BENCH=OFF -DCATHFLOW_BUILD_EXAMPLES=OFF -DCATHFLOW_BUILD_EDITOR=OFF
  run "tsan build" cmake --build build-tsan-ci -j "${CATHFLOW_JOBS:-$(nproc)}" \
    --target cathflow core_graph_tests nodes_devices_tests nodes_io_tests
  stage_done "tsan build" "$t"
  t=$(date +%s)
  # Every core test (the executor, batch and live; the CLI's run, stop and signals), and the live
  # tests of io and devices: frame ring (cross-process seqlock), live cardiac phase, tracking,
  # record/replay.
  tsan_env="TSAN_OPTIONS=suppressions=$root/scripts/tsan.supp:halt_on_error=1:second_deadlock_stack=1"
  run "tsan tests (core)" env "$tsan_env" ctest --test-dir build-tsan-ci --output-on-failure \
    -j "$jobs" --timeout 1800 -L core_graph
  run "tsan tests (io, devices)" env "$tsan_env" ctest --test-dir build-tsan-ci \
    --output-on-failure -j "$jobs" --timeout 1800 -R "$tsan_tests" -L 'nodes_devices|nodes_io'
  stage_done "tsan tests" "$t"
fi

if has fuzz; then
  t=$(date +%s)
  run "fuzz" ./scripts/fuzz.sh "${CATHFLOW_FUZZ_SECONDS:-60}"
  stage_done "fuzz (build + 6 targets)" "$t"
fi

echo "== test.sh stage times:"
printf '   %s\n' "${timing[@]}"
echo "   total: $(( $(date +%s) - t_start )) s"
if [ ${#failed[@]} -gt 0 ]; then
  echo "== test.sh: FAILED stages: ${failed[*]}"
  exit 1
fi
echo "== test.sh: all stages passed"
