#!/usr/bin/env bash
# The measurement behind DiffTOP's anchor (README, known deviations): DiffTOP+BC on lift_cube (state
# observations, 100 demonstrations, a BC base trained for 2000 steps), 30 training steps with and without
# the anchor (magnitude_weight (a - a_init) with cost_init_scale 0.01), logging the loss terms every 10
# steps. Writes results/anchor/<variant>/{config.yaml,train_log.jsonl} and results/anchor/summary.md.
#   scripts/anchor_ablation.sh
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bin="$root/build/difftop"
out="$root/results/anchor"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
mkdir -p "$out"
"$bin" demos --task lift_cube --episodes 100 --out "$work/lift.h5" > /dev/null
"$bin" train --task lift_cube --policy bc --obs state --demos "$work/lift.h5" --steps 2000 --out "$work/bc" --quiet
printf 'model: {magnitude_weight: 0.0, cost_init_scale: 1.0}\ntrain: {log_every: 10}\n' > "$work/without.yaml"
printf 'train: {log_every: 10}\n' > "$work/with.yaml"   # the default config: the anchor is on
{
  echo "# DiffTOP+BC on lift_cube (state): the BC term of the loss with and without the anchor"
  echo
  echo "Produced by scripts/anchor_ablation.sh at commit $(git -C "$root" rev-parse --short HEAD)."
  echo "Each run: \`difftop train --task lift_cube --policy difftop --obs state --base <bc> --steps 30 --config <variant>.yaml\`"
  echo "(resolved configs beside this file)."
  echo
  echo "| variant | loss_bc at step 10 | 20 | 30 |"
  echo "|---|---|---|---|"
} > "$out/summary.md"
for v in without with; do
  "$bin" train --task lift_cube --policy difftop --obs state --demos "$work/lift.h5" --base "$work/bc" \
    --config "$work/$v.yaml" --steps 30 --out "$work/$v" --quiet
  mkdir -p "$out/$v"
  cp "$work/$v/config.yaml" "$work/$v/train_log.jsonl" "$out/$v/"
  python3 - "$out/$v/train_log.jsonl" "$v" >> "$out/summary.md" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
print(f"| {sys.argv[2]} anchor | " + " | ".join(f"{r['loss_bc']:.4f}" for r in rows) + " |")
PY
done
cat "$out/summary.md"
