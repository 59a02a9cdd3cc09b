#!/usr/bin/env bash
# Builds the libFuzzer harnesses of fuzz/ (clang, -DDIFFTOP_FUZZ=ON) into build-fuzz/ and runs each for a
# given time, one after another (DIFFTOP_FUZZ_JOBS=2: two at a time), at the lowest CPU priority.
#
#   scripts/fuzz.sh [seconds per fuzzer (default 600)] [fuzzer names (default: all)]
#   scripts/fuzz.sh 60 json task_config
#
# Fuzzers: task_config, policy_config, demo_file, checkpoint, json (fuzz/README.md). Each starts from its
# seed corpus fuzz/corpus/<name>/ (read only) and keeps what it finds in build-fuzz/corpus/<name>/; a
# finding (a crash, an uncaught exception other than ConfigError / DataError, a sanitizer report, an
# input slower than 10 s or using over 2 GiB) is written to build-fuzz/artifacts/<name>/ and the log is
# build-fuzz/logs/<name>.log. Exits 1 when any fuzzer found something. DIFFTOP_FUZZ_SKIP_BUILD=1: no build.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
seconds="${1:-600}"
shift || true
names=("$@")
[[ ${#names[@]} -gt 0 ]] || names=(task_config policy_config demo_file checkpoint json)
jobs="${DIFFTOP_FUZZ_JOBS:-1}"
build="$root/build-fuzz"
cc="${DIFFTOP_FUZZ_CC:-clang-14}"
cxx="${DIFFTOP_FUZZ_CXX:-clang++-14}"

if [[ -z "${DIFFTOP_FUZZ_SKIP_BUILD:-}" ]]; then  # set: run the harnesses already built
launcher=()
command -v ccache > /dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_C_COMPILER="$cc" -DCMAKE_CXX_COMPILER="$cxx" \
  -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" -DDIFFTOP_FUZZ=ON \
  -DDIFFTOP_BUILD_TESTS=OFF -DDIFFTOP_BUILD_BENCH=OFF "${launcher[@]}" > "$build.configure.log"
cmake --build "$build" -j "${DIFFTOP_BUILD_JOBS:-$(nproc)}" --target "${names[@]/#/fuzz_}"
fi

# Leaks are findings too, except those of the system libraries named in scripts/sanitize.supp.
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:symbolize=1:detect_stack_use_after_return=1"
export LSAN_OPTIONS="suppressions=$root/scripts/sanitize.supp:print_suppressions=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"

run_one() {
  local name="$1"
  mkdir -p "$build/corpus/$name" "$build/artifacts/$name" "$build/logs"
  local start=$SECONDS rc=0
  nice -n 19 "$build/fuzz/fuzz_$name" "$build/corpus/$name" "$root/fuzz/corpus/$name" \
    -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
    -artifact_prefix="$build/artifacts/$name/" > "$build/logs/$name.log" 2>&1 || rc=$?
  local runs
  runs="$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$build/logs/$name.log" | grep -o '[0-9]*$' || echo '?')"
  echo "fuzz_$name: exit $rc after $((SECONDS - start)) s, $runs inputs (log: $build/logs/$name.log)"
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
  echo "fuzz: findings (see build-fuzz/artifacts/ and the logs above)" >&2
  exit 1
fi
echo "fuzz: no findings"
