#!/usr/bin/env bash
# Builds the libFuzzer harnesses of fuzz/ in the sanitized build (scripts/sanitize_config.sh: build-sanitize/,
# clang, -DDIFFTOP_FUZZ=ON) and runs each for a given time, one after another (DIFFTOP_FUZZ_JOBS=2: two at
# a time), at the lowest CPU priority.
#
#   scripts/fuzz.sh [seconds per fuzzer (default 600)] [fuzzer names (default: all)]
#   scripts/fuzz.sh 60 json task_config
#
# Fuzzers: task_config, policy_config, demo_file, checkpoint, json (fuzz/README.md). Each starts from its
# seed corpus fuzz/corpus/<name>/ (read only) and keeps what it finds in build-sanitize/corpus/<name>/; a
# finding (a crash, an uncaught exception other than ConfigError / DataError, a sanitizer report, an
# input slower than 10 s or using over 2 GiB) is written to build-sanitize/artifacts/<name>/ and the log is
# build-sanitize/logs/<name>.log. Exits 1 when any fuzzer found something. DIFFTOP_FUZZ_SKIP_BUILD=1: no build.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
seconds="${1:-600}"
shift || true
names=("$@")
[[ ${#names[@]} -gt 0 ]] || names=(task_config policy_config demo_file checkpoint json)
jobs="${DIFFTOP_FUZZ_JOBS:-1}"
# shellcheck source=scripts/sanitize_config.sh
source "$root/scripts/sanitize_config.sh"
build="$(sanitized_build_dir "$root")"
if [[ -z "${DIFFTOP_FUZZ_SKIP_BUILD:-}" ]]; then  # set: run the harnesses already built
  configure_sanitized_build "$root"
  cmake --build "$build" -j "${DIFFTOP_BUILD_JOBS:-$(nproc)}" --target "${names[@]/#/fuzz_}"
fi
export_sanitizer_options "$root"
export ASAN_OPTIONS="$ASAN_OPTIONS:abort_on_error=1"

run_one() {
  local name="$1"
  mkdir -p "$build/corpus/$name" "$build/artifacts/$name" "$build/logs"
  local start=$SECONDS rc=0
  local keep_going=()
  # The HDF5 readers: HDF5 itself crashes on some corrupt files (fuzz/README.md), so these fuzzers run in
  # fork mode and go on after a finding; each one is still saved and counted below.
  [[ $name == demo_file || $name == checkpoint ]] && keep_going=(-fork=1 -ignore_crashes=1 -ignore_ooms=1 -ignore_timeouts=1)
  nice -n 19 "$build/fuzz/fuzz_$name" "$build/corpus/$name" "$root/fuzz/corpus/$name" \
    -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 "${keep_going[@]}" \
    -artifact_prefix="$build/artifacts/$name/" > "$build/logs/$name.log" 2>&1 || rc=$?
  local found
  found="$(find "$build/artifacts/$name" -type f | wc -l)"
  [[ $found -eq 0 ]] || rc=1
  local runs
  # The final stats, or in fork mode the last progress line ("#<inputs>: cov: ...").
  runs="$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$build/logs/$name.log" | grep -o '[0-9]*$' ||
    grep -oE '^#[0-9]+:' "$build/logs/$name.log" | tail -1 | tr -d '#:' || true)"
  echo "fuzz_$name: exit $rc after $((SECONDS - start)) s, $runs inputs, $found findings (log: $build/logs/$name.log)"
  return "$rc"
}

failed=0
pids=()
for name in "${names[@]}"; do
  run_one "$name" &
  pids+=($!)
  if [[ ${#pids[@]} -ge $jobs ]]; then
    wait "${pids[0]}" || failed=1
    pids=("${pids[@]:1}")
  fi
done
for pid in "${pids[@]}"; do wait "$pid" || failed=1; done
if [[ $failed -ne 0 ]]; then
  echo "fuzz: findings (see build-sanitize/artifacts/ and the logs above)" >&2
  exit 1
fi
echo "fuzz: no findings"
