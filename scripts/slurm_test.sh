#!/usr/bin/env bash
# `difftop bench --launcher slurm` on a real single-node Slurm (scripts/slurm_local.sh), end to end, on
# tests/data/suites/cluster.yaml (a base, a dependent, a cell that fails on purpose, a longer cell, a
# reference row; seconds each):
#   1. the suite run locally (--workers 2) and through Slurm (with --partition, --time, --mem,
#      --cpus-per-task and --sbatch-arg) give byte-identical episodes.jsonl, cells.jsonl, table.md and
#      table.csv; --status shows the failed cell with its error and log;
#   2. a second submission into the same --out without --resume is refused;
#   3. a submission whose running array task (the longer cell) is cancelled: --status shows the cell
#      missing with its Slurm log, `difftop report` says one cell has no result; --resume --launcher slurm
#      submits that one cell only, and the bytes are the local run's again; a further --resume submits
#      nothing.
# Starts its own daemons (state under a temporary directory, its own ports) and stops them on exit.
#
#   scripts/slurm_test.sh [build/difftop]      # ctest runs it with the label `slurm`
#
# Exit status 0: passed; 77: skipped (no Slurm, and installing it failed: not root, no sudo, no network);
# else failed.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
difftop="$(realpath "${1:-$root/build/difftop}")"
suite="$root/tests/data/suites/cluster.yaml"
work="$(mktemp -d "${TMPDIR:-/tmp}/difftop-slurm-test.XXXXXX")"
export DIFFTOP_SLURM_DIR="$work/slurm-daemons"
export DIFFTOP_SLURM_PORT="${DIFFTOP_SLURM_PORT:-$((20000 + $$ % 20000))}"

cleanup() {
  "$root/scripts/slurm_local.sh" stop || true
  rm -rf "$work"
}
trap cleanup EXIT

step() { echo "== $*"; }
fail() {
  echo "FAILED: $*" >&2
  exit 1
}

if ! command -v slurmctld >/dev/null; then
  if ! { [ "$(id -u)" -eq 0 ] || sudo -n true 2>/dev/null; } || ! "$root/scripts/slurm_local.sh" install; then
    echo "SKIPPED: Slurm is not installed and could not be installed (apt-get install slurm-wlm munge)"
    exit 77
  fi
fi
step "start Slurm"
eval "$("$root/scripts/slurm_local.sh" start)"
sinfo

# Waits until no job of ours is in the queue (at most $1 seconds).
wait_queue_empty() {
  local i
  for i in $(seq 1 "$1"); do
    [ -z "$(squeue -h -u "$(id -un)")" ] && return 0
    sleep 1
  done
  squeue
  fail "the jobs did not finish within $1 s"
}

same_bytes() {
  local f
  for f in episodes.jsonl cells.jsonl table.md table.csv; do
    cmp "$1/$f" "$2/$f" || fail "$f differs between $1 and $2"
  done
  echo "byte-identical: episodes.jsonl cells.jsonl table.md table.csv ($1 vs $2)"
}

step "local run (--workers 2)"
set +e
"$difftop" bench --suite "$suite" --out "$work/local" --workers 2 --quiet >"$work/local.txt" 2>&1
rc=$?
set -e
[ "$rc" -eq 3 ] || fail "the local run exited $rc, not 3 (one cell fails on purpose): $(cat "$work/local.txt")"

step "Slurm run (--array-parallelism 2, and every sbatch option of the launcher)"
"$difftop" bench --suite "$suite" --out "$work/slurm" --launcher slurm --array-parallelism 2 \
  --partition local --time 10:00 --mem 1G --cpus-per-task 1 --sbatch-arg=--nice=10
squeue
wait_queue_empty 300
same_bytes "$work/local" "$work/slurm"
"$difftop" bench --out "$work/slurm" --status | tee "$work/status.txt"
grep -q "4 done, 1 failed, 0 running, 0 pending, 0 missing" "$work/status.txt" || fail "--status counts"
grep -q "^failed   lift_cube/state/broken/seed0: training: --base: bc trains from demonstrations alone" \
  "$work/status.txt" || fail "--status does not show the failed cell's error"
grep -q "log $work/slurm/cells/lift_cube/state/broken/seed0/log.txt" "$work/status.txt" ||
  fail "--status does not name the failed cell's log"

step "a second submission without --resume is refused"
set +e
"$difftop" bench --suite "$suite" --out "$work/slurm" --launcher slurm >"$work/refused.txt" 2>&1
rc=$?
set -e
cat "$work/refused.txt"
[ "$rc" -eq 2 ] && grep -q "pass --resume" "$work/refused.txt" || fail "not refused (exit $rc)"

step "cancel the running task of the long cell, then --resume"
"$difftop" bench --suite "$suite" --out "$work/kill" --launcher slurm --array-parallelism 2
job="$(grep '"array":"s1-level0"' "$work/kill/slurm/jobs.jsonl" | sed 's/.*"job":"\([0-9]*\)".*/\1/')"
task="$(grep -n '^lift_cube/state/bc_long/seed0$' "$work/kill/slurm/s1-level0.txt" | cut -d: -f1)"
task=$((task - 1))
log="$work/kill/cells/lift_cube/state/bc_long/seed0/log.txt"
for i in $(seq 1 300); do
  state="$(squeue -h -r -j "${job}_${task}" -o %T 2>/dev/null || true)"
  [ "$state" = "RUNNING" ] && [ -s "$log" ] && break
  sleep 0.5
done
[ "$state" = "RUNNING" ] || fail "the long cell's task ${job}_${task} never ran"
sleep 1  # into training
"$difftop" bench --out "$work/kill" --status | grep "running  lift_cube/state/bc_long/seed0" ||
  fail "--status does not show the long cell running"
scancel "${job}_${task}"
wait_queue_empty 300
[ ! -f "$work/kill/cells/lift_cube/state/bc_long/seed0/result.json" ] || fail "the cancelled cell has a result"
"$difftop" bench --out "$work/kill" --status | tee "$work/status.txt"
grep -q "3 done, 1 failed, 0 running, 0 pending, 1 missing" "$work/status.txt" || fail "--status counts after the kill"
grep -q "^missing  lift_cube/state/bc_long/seed0: its Slurm task ${job}_${task} left the queue" "$work/status.txt" ||
  fail "--status does not show the cancelled cell"
"$difftop" report "$work/kill" | tee "$work/report.txt" | tail -n 2
grep -q "1 of 5 cells have no result yet" "$work/report.txt" || fail "report does not say one cell is missing"
"$difftop" bench --suite "$suite" --out "$work/kill" --launcher slurm --resume | tee "$work/resume.txt"
grep -q "5 cells, 1 submitted (4 finished earlier)" "$work/resume.txt" || fail "--resume did not submit the one cell"
wait_queue_empty 300
same_bytes "$work/local" "$work/kill"
"$difftop" bench --suite "$suite" --out "$work/kill" --launcher slurm --resume | tee "$work/resume.txt"
grep -q "5 cells, 0 submitted (5 finished earlier)" "$work/resume.txt" || fail "a finished run submitted cells again"

step "PASSED"
