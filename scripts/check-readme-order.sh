#!/usr/bin/env bash
# The README's two commands, in the README's order, on a fresh clone: `./scripts/main-job.sh`,
# then `./scripts/test.sh`. The test command must then build and run the tests, whatever the main
# job left in build/'s CMake cache (it once ran none and still said "all stages passed").
#
# Both run in a temporary clone of the committed HEAD, cut short so this fits in CI: core only
# (CATHFLOW_NODE_FOLDERS=io: core, io, the CLI, their tests and the examples), the main job on
# graphs/diamond_demo.json (a second), the test command's release stage alone. The test stage
# must run as many tests as the same folders have in the full build in build/ (when build/ holds
# one with tests; otherwise the floor is "more than none"), and the main job must have left its
# output. Exit 0 when both hold; the clone is removed either way (CATHFLOW_KEEP_CLONE=1 keeps it).
#
# Usage: scripts/check-readme-order.sh [REPO]   (default: this repository)
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
repo=${1:-$root}
tmp=$(mktemp -d "${TMPDIR:-/tmp}/cathflow-readme.XXXXXX")
cleanup() { [ "${CATHFLOW_KEEP_CLONE:-0}" = 1 ] && echo "readme-order: kept $tmp" || rm -rf "$tmp"; }
trap cleanup EXIT
fail() { echo "readme-order: FAILED: $*"; exit 1; }

git clone -q --no-hardlinks "$repo" "$tmp/repo"
cd "$tmp/repo"
echo "readme-order: clone of $(git rev-parse --short HEAD) in $tmp/repo"
# The clone sits elsewhere, so point its tests at the same shared data as ours.
export CATHFLOW_SHARED_DATA=${CATHFLOW_SHARED_DATA:-$root/../shared/data}
export CATHFLOW_NODE_FOLDERS=io

# 1. The main job, first, as the README says (cut to a tiny graph).
CATHFLOW_MAIN_GRAPH=graphs/diamond_demo.json ./scripts/main-job.sh >"$tmp/main-job.log" 2>&1 ||
  { tail -30 "$tmp/main-job.log"; fail "the main job (scripts/main-job.sh) exited non-zero"; }
[ -s out/main-job/sums.csv ] || fail "the main job left no out/main-job/sums.csv"
echo "readme-order: main job ok ($(wc -l <out/main-job/sums.csv) lines in out/main-job/sums.csv)"

# 2. The test command, second, on the build folder the main job configured.
rc=0
CATHFLOW_CI_STAGES=release ./scripts/test.sh >"$tmp/test.log" 2>&1 || rc=$?
ran=$(sed -n "s/^== test.sh: stage 'release' ran \([0-9][0-9]*\) tests.*/\1/p" "$tmp/test.log" | tail -1)
ran=${ran:-0}
[ "$rc" -eq 0 ] || { tail -40 "$tmp/test.log"; fail "the test command exited $rc after the main job"; }

# What the same folders hold in the full build: the tests of core and io, and the examples.
expected=1
if [ -f "$root/build/CTestTestfile.cmake" ]; then
  n=$(ctest --test-dir "$root/build" -N -L '^(core_graph|nodes_io|examples)$' 2>/dev/null |
    sed -n 's/^Total Tests: \([0-9]*\)/\1/p')
  [ "${n:-0}" -gt 0 ] && expected=$n
fi
echo "readme-order: the test command ran $ran tests after the main job (expected at least $expected)"
[ "$ran" -ge "$expected" ] || fail "the test command ran $ran tests, expected at least $expected"
echo "readme-order: ok"
