#!/usr/bin/env bash
# Installs the packages, builds everything and runs every test (the README's test command), then
# the reliability stages (CI runs all of them through .ci/run):
#   1. Release build in build/, the whole test suite;
#   2. the libFuzzer targets of tests/fuzz, 60 s each, two at a time (scripts/fuzz.sh);
#   3. (opt-in: CATHFLOW_CI_STAGES="release asan fuzz") ASan + UBSan build in build-asan/ (no
#      benches, examples or editor), the whole test suite except the OpenGL/Xvfb tests (Mesa's
#      uninstrumented drivers) — not in the default stages: with it the CI run exceeds 30 minutes
#      on 2 cores;
#   4. (opt-in, "tsan") ThreadSanitizer build in build-tsan-ci/ (core + devices +
#      io) running the executor, live-run, frame-ring and record/replay tests with scripts/tsan.supp:
#      Debian's libtbb is not instrumented, so TSan still reports TBB's task hand-offs (see there).
# Every stage runs even when an earlier one failed; the exit status is non-zero when the build,
# the format check or any test of any stage failed. Each stage's time is printed at the end.
# Env: CATHFLOW_TEST_JOBS (ctest jobs, 2), CATHFLOW_CI_STAGES (default "release fuzz"; add
#      "asan" and "tsan"), CATHFLOW_FUZZ_SECONDS (60).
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

if has asan; then
  t=$(date +%s)
  run "asan configure" cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=Release \
    -DCATHFLOW_SANITIZE=address -DCATHFLOW_BUILD_BENCH=OFF -DCATHFLOW_BUILD_EXAMPLES=OFF \
    -DCATHFLOW_BUILD_EDITOR=OFF
  run "asan build" cmake --build build-asan -j "${CATHFLOW_JOBS:-$(nproc)}"
  stage_done "asan build" "$t"
  t=$(date +%s)
  # detect_leaks: LeakSanitizer on; suppressions only for third-party libraries (scripts/lsan.supp).
  ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:strict_string_checks=1" \
    LSAN_OPTIONS="suppressions=$root/scripts/lsan.supp:print_suppressions=0" \
    UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1" \
    run "asan tests" ctest --test-dir build-asan --output-on-failure -j "$jobs" --timeout 1800 -LE gl
  stage_done "asan tests" "$t"
fi

if has tsan; then
  t=$(date +%s)
  run "tsan configure" cmake -S . -B build-tsan-ci -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCATHFLOW_SANITIZE=thread -DCATHFLOW_NODE_FOLDERS="io;devices" -DCATHFLOW_BUILD_RENDER=OFF \
    -DCATHFLOW_BUILD_BENCH=OFF -DCATHFLOW_BUILD_EXAMPLES=OFF -DCATHFLOW_BUILD_EDITOR=OFF
  run "tsan build" cmake --build build-tsan-ci -j "${CATHFLOW_JOBS:-$(nproc)}" \
    --target cathflow core_graph_tests nodes_devices_tests nodes_io_tests
  stage_done "tsan build" "$t"
  t=$(date +%s)
  # The executor (batch and live), the live-run and CLI-stop tests, the frame ring (cross-process
  # seqlock), live cardiac phase and record/replay.
  TSAN_OPTIONS="suppressions=$root/scripts/tsan.supp:halt_on_error=1:second_deadlock_stack=1" \
    run "tsan tests" ctest --test-dir build-tsan-ci --output-on-failure -j "$jobs" --timeout 1800 \
      -R 'live|Live|stop|on_error|diamond|chain|fan-out|drop_oldest|realtime|simulated|stale|frame ring|FrameGrabberShm|record|replay|Recorder|Replayer' \
      -L 'core_graph|nodes_devices|nodes_io' 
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
