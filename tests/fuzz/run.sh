#!/usr/bin/env bash
# Builds the libFuzzer targets (preset "fuzz", clang 14) and runs each for a bounded time on a
# scratch copy of its seed corpus (tests/fuzz/corpus/<name>/ is read, never written).
#   tests/fuzz/run.sh [-j JOBS] [SECONDS_PER_TARGET=60] [TARGET ...]
# JOBS targets run at a time (default 1; each fuzzer is one process), each for SECONDS of wall
# time. Prints, per target in the order given, the executions and the final coverage line; exits
# non-zero on a crash or a violated invariant (the crashing input is left in build/fuzz/artifacts/).
set -euo pipefail
cd "$(dirname "$0")/../.."
jobs=1
if [ "${1:-}" = -j ]; then
  jobs=${2:-}
  shift 2 || true
fi
case "$jobs" in '' | *[!0-9]* | 0) echo "error: -j needs a positive number of jobs"; exit 2 ;; esac
seconds=${1:-60}
shift || true
cmake --preset fuzz >/dev/null
cmake --build --preset fuzz >/dev/null
targets=("$@")
if ((${#targets[@]} == 0)); then
  for exe in build/fuzz/tests/fuzz/fuzz_*; do targets+=("$(basename "$exe" | sed 's/^fuzz_//')"); done
fi
mkdir -p build/fuzz/artifacts

# run_target NAME: one fuzzer on a scratch corpus; its summary (or its log's tail and FAILED) to
# build/fuzz/fuzz_NAME.summary; the status is the fuzzer's.
run_target() {
  local name=$1 scratch log summary runs cov
  scratch=$(mktemp -d)
  log="build/fuzz/fuzz_${name}.log"
  summary="build/fuzz/fuzz_${name}.summary"
  if ! "build/fuzz/tests/fuzz/fuzz_${name}" -max_total_time="$seconds" -rss_limit_mb=2048 \
        -print_final_stats=1 -artifact_prefix="build/fuzz/artifacts/${name}-" \
        "$scratch" "tests/fuzz/corpus/${name}" >"$log" 2>&1; then
    { tail -n 40 "$log"; echo "fuzz_${name}: FAILED (log: $log)"; } >"$summary"
    rm -rf "$scratch"
    return 1
  fi
  runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log")
  cov=$(grep -E '^#[0-9]+' "$log" | tail -n 1 | sed -E 's/^#([0-9]+)[[:space:]]+[A-Z]+[[:space:]]+//' | cut -c1-60)
  echo "fuzz_${name}: ${runs:-?} executions in ${seconds}s, no failure (${cov})" >"$summary"
  rm -rf "$scratch"
}

# The targets in groups of JOBS; each group's summaries are printed in order once it has ended.
failed=0
for ((first = 0; first < ${#targets[@]}; first += jobs)); do
  group=("${targets[@]:first:jobs}")
  pids=()
  for name in "${group[@]}"; do
    run_target "$name" &
    pids+=($!)
  done
  for i in "${!group[@]}"; do
    status=0
    wait "${pids[$i]}" || status=$?
    cat "build/fuzz/fuzz_${group[$i]}.summary"
    [ "$status" = 0 ] || failed=1
  done
  [ "$failed" = 0 ] || exit 1
done
