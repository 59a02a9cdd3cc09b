#!/usr/bin/env bash
# Runs the microbenchmark groups the README quotes and stores each group's output under results/bench/
# (<group>.txt: the human-readable table; <group>.json: Google Benchmark's JSON, with the machine's
# context), stamped with the commit. Run it on an otherwise idle machine: the figures are wall-clock.
#   scripts/run_benchmarks.sh                 # every group
#   scripts/run_benchmarks.sh theseus_problem # one group (a --benchmark_filter regex)
# (train_step/ alone, with the PyTorch peer beside it: scripts/train_step_table.sh.)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="$root/results/bench"
mkdir -p "$out"
groups=("$@")
if ((${#groups[@]} == 0)); then
  groups=(physics_step control_step render/ pointcloud/ mlp/ gemm/ encoder/ theseus_problem difftop_solver policy/ train_step/)
fi
commit="$(git -C "$root" rev-parse --short HEAD)"
for g in "${groups[@]}"; do
  name="$(echo "$g" | tr -c 'a-zA-Z0-9_\n' '_' | sed 's/_*$//')"
  {
    echo "# ./build/difftop_bench --benchmark_filter='$g' --benchmark_repetitions=3 --benchmark_report_aggregates_only=true"
    echo "# commit $commit, $(date -u +%Y-%m-%dT%H:%MZ), load average $(cut -d' ' -f1-3 /proc/loadavg)"
    "$root/build/difftop_bench" --benchmark_filter="$g" --benchmark_repetitions=3 \
      --benchmark_report_aggregates_only=true --benchmark_out="$out/$name.json" --benchmark_out_format=json 2>&1
  } | tee "$out/$name.txt"
done
