#!/usr/bin/env bash
# Measures every registered task's scripted expert on the first 100 training seeds and writes
# results/experts/experts.md (the table the README quotes) with the commands and the resolved configs.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="$root/results/experts"
mkdir -p "$out"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
{
  echo "# Scripted experts: success on 100 seeded episodes of their own reset distribution"
  echo
  echo "Produced by \`scripts/measure_experts.sh\` at commit $(git -C "$root" rev-parse --short HEAD) on $(date -u +%Y-%m-%d)."
  echo "Each row: \`build/difftop demos --task <task> --episodes 100 --out <tmp>.h5\` (training seeds 0..99),"
  echo "then \`build/difftop inspect\` on the file. Resolved configs: \`<task>.config.yaml\` beside this file."
  echo
  echo "| task | expert success (100 seeds) | episode length (min / mean / max steps) | expert modes |"
  echo "|---|---|---|---|"
} >"$out/experts.md"
for task in lift_cube push_t stack_cube peg_insertion open_drawer cartpole_swingup reacher_easy reacher_hard reach; do
  log="$("$root/build/difftop" demos --task "$task" --episodes 100 --out "$tmp/$task.h5" 2>/dev/null)"
  rate="$(sed -n 's/.*expert succeeded on \([0-9]*\/[0-9]*\) seeds.*/\1/p' <<<"$log")"
  info="$("$root/build/difftop" inspect "$tmp/$task.h5")"
  lengths="$(sed -n 's/^lengths: *min \([0-9]*\), mean \([0-9.]*\), max \([0-9]*\)/\1 \/ \2 \/ \3/p' <<<"$info")"
  modes="$(sed -n 's/^modes: *//p' <<<"$info")"
  echo "| $task | $rate | $lengths | ${modes:--} |" >>"$out/experts.md"
  "$root/build/difftop" config --task "$task" >"$out/$task.config.yaml"
done
cat "$out/experts.md"
