#!/usr/bin/env bash
# The observation-mode tables of the README (issues 4 and 5), run with the command line directly:
# for lift_cube and push_t, BC under state, rgb and pointcloud observations, and under rgb and
# pointcloud DiffTOP on the BC base against DiffTOP from the zero and the Gaussian initial chunk (the
# paper's initialization ablation). Every cell keeps its resolved configs (config.yaml, task.yaml),
# its train_log.jsonl and its episodes.jsonl; all episodes are concatenated into <out>/episodes.jsonl,
# from which `build/difftop report <out>` builds the table.
#   scripts/run_obs_tables.sh [<out dir>]      (default: results/obs_tables)
# Sizes (steps, episodes) are the variables below; the run takes about two hours on one core.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="${1:-$root/results/obs_tables}"
bin="$root/build/difftop"
demos=100        # expert demonstrations per task (training seeds 0..99)
bc_steps=1000    # BC training steps (batch 64) under rgb / pointcloud; state uses its config's 3000
difftop_steps=400
episodes=50      # evaluation episodes (held-out seeds from 100000)
mkdir -p "$out/demos"
cell() {  # cell <task> <obs> <name> <train args...>
  local task=$1 obs=$2 name=$3
  shift 3
  local dir="$out/cells/$task/$obs/$name"
  if [[ -f "$dir/episodes.jsonl" ]]; then return; fi  # finished earlier: resume
  mkdir -p "$dir"
  echo "== $task / $obs / $name: train $*"
  "$bin" train --task "$task" --obs "$obs" --demos "$out/demos/$task.h5" --out "$dir/checkpoint" --quiet "$@"
  cp "$dir/checkpoint/config.yaml" "$dir/checkpoint/task.yaml" "$dir/checkpoint/train_log.jsonl" "$dir/"
  "$bin" eval --checkpoint "$dir/checkpoint" --episodes "$episodes" --out "$dir/episodes.jsonl.tmp" --quiet
  mv "$dir/episodes.jsonl.tmp" "$dir/episodes.jsonl"
}
for task in lift_cube push_t; do
  if [[ ! -f "$out/demos/$task.h5" ]]; then
    "$bin" demos --task "$task" --episodes "$demos" --obs state,rgb,pointcloud --out "$out/demos/$task.h5.tmp"
    mv "$out/demos/$task.h5.tmp" "$out/demos/$task.h5"
  fi
  cell "$task" state bc --policy bc
  for obs in rgb pointcloud; do
    cell "$task" "$obs" bc --policy bc --steps "$bc_steps"
    bc="$out/cells/$task/$obs/bc/checkpoint"
    cell "$task" "$obs" difftop+bc --policy difftop --steps "$difftop_steps" --base "$bc"
    cell "$task" "$obs" difftop_zero_init --policy difftop --steps "$difftop_steps" \
      --config "$root/policy/configs/difftop_zero_init.yaml"
    cell "$task" "$obs" difftop_gaussian_init --policy difftop --steps "$difftop_steps" \
      --config "$root/policy/configs/difftop_gaussian_init.yaml"
  done
done
find "$out/cells" -name episodes.jsonl | sort | xargs cat > "$out/episodes.jsonl"
echo "episodes: $out/episodes.jsonl"
