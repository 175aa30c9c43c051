#!/usr/bin/env bash
# Builds the libFuzzer targets (tests/fuzz, clang-14, ASan+UBSan) into build-fuzz/ and runs each
# for SECONDS (default 60) — the CI stage and the long local runs:
#   scripts/fuzz.sh [SECONDS] [TARGET...]          e.g. scripts/fuzz.sh 600 wfdb dicom
# Seeds: tests/fuzz/<target>/corpus (committed, small) plus, read at run time, the saved graphs
# and calibration examples and ../shared/data (DICOM, WFDB) when present. New inputs go to a
# working corpus in build-fuzz/corpus/<target> (never into the repository). A crash, leak,
# timeout or sanitizer report fails the script; the input is kept in build-fuzz/artifacts/.
# Env: CATHFLOW_FUZZ_BUILD (folder, default build-fuzz), CATHFLOW_JOBS (build jobs).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
source scripts/options.sh  # every option stated; the fuzz targets need every node folder
secs=${1:-60}
shift || true
all=(graph calibration wfdb frame_ring session dicom)
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=("${all[@]}")
bdir=${CATHFLOW_FUZZ_BUILD:-build-fuzz}
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
cmake -S . -B "$bdir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 "${launcher[@]}" \
  -DCATHFLOW_BUILD_FUZZ=ON -DCATHFLOW_BUILD_TESTS=OFF -DCATHFLOW_BUILD_EDITOR=OFF \
  -DCATHFLOW_BUILD_BENCH=OFF -DCATHFLOW_BUILD_EXAMPLES=OFF -DCATHFLOW_SANITIZE= \
  -DCATHFLOW_BUILD_RENDER=ON "-DCATHFLOW_NODE_FOLDERS=$all_node_folders" >/dev/null
cmake --build "$bdir" -j "${CATHFLOW_JOBS:-$(nproc)}" --target fuzzers
shared=$root/../shared/data
# Each target in its own function; CATHFLOW_FUZZ_PARALLEL (default: the number of cores) run at
# once, so CI's six 60-second runs take three minutes on two cores.
fuzz_one() {
  local t=$1
  local work=$bdir/corpus/$t art=$bdir/artifacts/$t
  mkdir -p "$work" "$art"
  seeds=("$root/tests/fuzz/$t/corpus")
  opts=(-max_len=65536)
  case $t in
    graph) seeds+=("$root/graphs") ;;
    calibration) seeds+=("$root/graphs/calibration") ;;
    dicom)
      [ -d "$shared/dicom/pydicom" ] && seeds+=("$shared/dicom/pydicom")
      [ -d "$shared/dicom/rvsc-p09" ] && seeds+=("$shared/dicom/rvsc-p09")
      opts=(-max_len=131072 -timeout=30) ;;
    wfdb)
      if [ -f "$shared/ecg/mitbih/100.hea" ]; then
        # Record 100's header cut to 600 samples, NUL, the first 600 frames of 100.dat; and the
        # first annotations of 100.atr.
        mkdir -p "$bdir/seeds/wfdb"
        { sed 's/ 650000 / 600 /' "$shared/ecg/mitbih/100.hea"; printf '\0'
          head -c 1800 "$shared/ecg/mitbih/100.dat"; } >"$bdir/seeds/wfdb/mitbih100_600"
        { printf '100 2 360\0'; head -c 2048 "$shared/ecg/mitbih/100.atr"; } >"$bdir/seeds/wfdb/mitbih100_atr"
        seeds+=("$bdir/seeds/wfdb")
      fi ;;
  esac
  echo "== fuzz $t for ${secs}s (seeds: ${seeds[*]#$root/})"
  # Later flags win: the target's own options come last.
  if ! "$bdir/bin/fuzz/${t}_fuzz" "$work" "${seeds[@]}" -max_total_time="$secs" \
      -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 -artifact_prefix="$art/" "${opts[@]}" \
      >"$bdir/$t.log" 2>&1; then
    echo "FUZZ FAILURE in $t (input kept in $art/):"
    tail -n 60 "$bdir/$t.log"
    return 1
  fi
  grep -E "stat::number_of_executed_units|cov:" "$bdir/$t.log" | tail -n 2 || true
}
parallel=${CATHFLOW_FUZZ_PARALLEL:-$(nproc)}
status=0
pids=()
for t in "${targets[@]}"; do
  while [ "$(jobs -rp | wc -l)" -ge "$parallel" ]; do sleep 1; done
  fuzz_one "$t" &
  pids+=($!)
done
for p in "${pids[@]}"; do wait "$p" || status=1; done
exit $status
