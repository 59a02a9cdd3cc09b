#!/usr/bin/env bash
# The sanitizer job: builds the unit tests and the CLI with AddressSanitizer and UndefinedBehaviorSanitizer
# (-O1, frame pointers, UBSan aborting on the first report) into build-sanitize/, then runs the unit tests
# (ctest -L unit) and a short pipeline (demos with every observation mode, train, eval, and bench of the
# runner's tiny test suite with two workers) under them. Exits non-zero on a failed test or step and on any
# sanitizer report, of the tests, the CLI or a child process (every report is also written to
# build-sanitize/reports/). Only the system libraries named in scripts/sanitize.supp are suppressed.
#
#   scripts/sanitize.sh            # clang-14 (DIFFTOP_SANITIZE_CC / DIFFTOP_SANITIZE_CXX: e.g. gcc / g++)
#   DIFFTOP_TEST_JOBS=2 scripts/sanitize.sh
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="$root/build-sanitize"
cc="${DIFFTOP_SANITIZE_CC:-clang-14}"
cxx="${DIFFTOP_SANITIZE_CXX:-clang++-14}"
jobs="${DIFFTOP_TEST_JOBS:-$(nproc)}"
build_jobs="${DIFFTOP_BUILD_JOBS:-$jobs}"
start=$SECONDS

flags="-O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=undefined"
launcher=()
command -v ccache > /dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
mkdir -p "$build"
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_C_COMPILER="$cc" -DCMAKE_CXX_COMPILER="$cxx" \
  -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="$flags" \
  -DCMAKE_C_FLAGS_RELWITHDEBINFO="$flags" -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" \
  -DCMAKE_SHARED_LINKER_FLAGS="-fsanitize=address,undefined" -DDIFFTOP_BUILD_BENCH=OFF "${launcher[@]}" \
  > "$build/configure.log"
targets=(difftop)
while read -r t; do targets+=("$t"); done < <(ninja -C "$build" -t targets all | grep -o '^difftop_[a-z]*_tests:' | tr -d :)
cmake --build "$build" -j "$build_jobs" --target "${targets[@]}"
echo "sanitize: built in $((SECONDS - start)) s"

reports="$build/reports"
rm -rf "$reports"
mkdir -p "$reports"
# Leak checking is on: only the system libraries of scripts/sanitize.supp (Mesa's EGL / llvmpipe stack,
# ...) are exempt. log_path: every process (tests, workers) writes its reports to a file of its own.
export ASAN_OPTIONS="detect_leaks=1:detect_stack_use_after_return=1:strict_string_checks=1:check_initialization_order=1:log_path=$reports/asan:symbolize=1"
export LSAN_OPTIONS="suppressions=$root/scripts/sanitize.supp:print_suppressions=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:log_path=$reports/ubsan"

status=0
(cd "$build" && ctest -L unit --output-on-failure -j "$jobs" --timeout 1800) || status=1
echo "sanitize: unit tests done at $((SECONDS - start)) s"

# The pipeline: every command of a short benchmark, in a scratch directory.
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cli="$build/difftop"
pipeline() {
  set -e
  "$cli" demos --task lift_cube --episodes 2 --obs state,rgb,pointcloud --out "$work/demos.h5"
  "$cli" inspect "$work/demos.h5"
  "$cli" train --task lift_cube --policy bc --obs state --demos "$work/demos.h5" --out "$work/bc" \
    --config "$root/tests/data/suites/bc_tiny.yaml" --steps 20 --quiet
  "$cli" eval --checkpoint "$work/bc" --episodes 2 --quiet
  "$cli" bench --suite "$root/tests/data/suites/tiny.yaml" --out "$work/bench" --workers 2 --quiet
}
(pipeline) > "$build/pipeline.log" 2>&1 || { status=1; echo "sanitize: pipeline failed:"; tail -30 "$build/pipeline.log"; }
echo "sanitize: pipeline done at $((SECONDS - start)) s (log: $build/pipeline.log)"

if compgen -G "$reports/*" > /dev/null; then
  status=1
  echo "sanitize: sanitizer reports:"
  for f in "$reports"/*; do
    echo "== $f"
    head -40 "$f"
  done
fi
if [[ $status -eq 0 ]]; then
  echo "sanitize: passed in $((SECONDS - start)) s"
else
  echo "sanitize: FAILED after $((SECONDS - start)) s" >&2
fi
exit "$status"
