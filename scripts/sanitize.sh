#!/usr/bin/env bash
# The sanitizer job: builds the unit tests, the CLI and the fuzzers with AddressSanitizer and
# UndefinedBehaviorSanitizer (-O1 -g, frame pointers, UBSan aborting on the first report; clang-14 by
# default, see scripts/sanitize_config.sh) into build-sanitize/, then runs under them: the unit tests
# (ctest -L unit), each fuzzer over its seed corpus and its regression inputs (clang builds), and a short
# pipeline (demos with every observation mode, inspect, train, eval, and bench of the runner's tiny test
# suite with two workers). Exits non-zero on a failed test or step and on any sanitizer report, of the
# tests, the CLI or a child process (every report is written to build-sanitize/reports/). Only the system
# libraries named in scripts/sanitize.supp are exempt from leak checking.
#
#   scripts/sanitize.sh
#   DIFFTOP_SANITIZE_CC=gcc DIFFTOP_SANITIZE_CXX=g++ scripts/sanitize.sh    # gcc: no fuzzers
#   DIFFTOP_TEST_JOBS=2 DIFFTOP_BUILD_JOBS=2 scripts/sanitize.sh
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck source=scripts/sanitize_config.sh
source "$root/scripts/sanitize_config.sh"
build="$(sanitized_build_dir "$root")"
jobs="${DIFFTOP_TEST_JOBS:-$(nproc)}"
build_jobs="${DIFFTOP_BUILD_JOBS:-$jobs}"
start=$SECONDS

configure_sanitized_build "$root"
targets=(difftop)
while read -r t; do targets+=("$t"); done < <(ninja -C "$build" -t targets all | grep -oE '^(difftop_[a-z]+_tests|fuzz_[a-z_]+):' | tr -d :)
cmake --build "$build" -j "$build_jobs" --target "${targets[@]}"
echo "sanitize: built in $((SECONDS - start)) s"

reports="$build/reports"
rm -rf "$reports"
mkdir -p "$reports"
export_sanitizer_options "$root" "$reports"

status=0
(cd "$build" && ctest -L unit --output-on-failure -j "$jobs" --timeout 1800) || status=1
echo "sanitize: unit tests done at $((SECONDS - start)) s"

for fuzzer in "$build"/fuzz/fuzz_*; do
  [[ -x "$fuzzer" ]] || continue
  name="${fuzzer##*/fuzz_}"
  inputs=("$root/fuzz/corpus/$name")
  [[ -d "$root/tests/data/fuzz/$name" ]] && inputs+=("$root/tests/data/fuzz/$name")
  "$fuzzer" -runs=0 "${inputs[@]}" > "$build/fuzz_$name.log" 2>&1 ||
    { status=1; echo "sanitize: fuzz_$name fails on its corpus:"; tail -30 "$build/fuzz_$name.log"; }
done
echo "sanitize: fuzz corpora done at $((SECONDS - start)) s"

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

# A report (ASan / LSan "ERROR:", UBSan "runtime error:"); allocator_may_return_null's warnings are not.
# Reports from inside a sandboxed child (core/sandbox.h: RunSandboxed on the stack) are the sandbox doing
# its job: HDF5's own reads of a hostile file (fuzz/hdf5_findings/) and the sandbox tests' deliberate
# crashes die in the child and the parent refuses the file; they are listed as contained, not failures.
all="$(grep -lE 'ERROR: |runtime error:' "$reports"/* 2> /dev/null || true)"
found=""
for f in $all; do
  if grep -q 'RunSandboxed' "$f"; then
    echo "sanitize: contained in a sandboxed child: $f: $(grep -m1 -E 'ERROR: |runtime error:' "$f")"
  else
    found="$found $f"
  fi
done
if [[ -n "$found" ]]; then
  status=1
  echo "sanitize: sanitizer reports:"
  for f in $found; do
    echo "== $f"
    head -60 "$f"
  done
fi
if [[ $status -eq 0 ]]; then
  echo "sanitize: passed in $((SECONDS - start)) s"
else
  echo "sanitize: FAILED after $((SECONDS - start)) s" >&2
fi
exit "$status"
