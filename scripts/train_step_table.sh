#!/usr/bin/env bash
# Our training step against the PyTorch peer, every policy and observation mode at 1 and 2 threads, into
# results/bench/train_step.md (the table), train_step.json (our Google Benchmark runs) and
# train_step_peer.jsonl (the peer's lines, with the BLAS it loaded). Builds nothing: build difftop_bench
# first (cmake --build build --target difftop_bench).
#   scripts/train_step_table.sh                        # every row, 2 rounds, on an otherwise idle machine
#   scripts/train_step_table.sh --rounds 3 --label "preliminary, loaded machine" --only 'bc|ibc'
#   scripts/train_step_table.sh --modes state --out-dir /tmp/recheck   # the state rows only, elsewhere
# Each round runs, row by row, ours (both thread counts, one process) then the peer at 1 and at 2 threads,
# so ours and the peer alternate on the same machine state; each figure is the fastest step over the rounds
# (ours: the benchmark's ms/step_min; the peer: its fastest step). The peer runs with Debian's torch
# on OpenBLAS (openmp build, OPENBLAS_CORETYPE / OPENBLAS_L2_SIZE unset), see bench/peers/torch_train_step.py.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
rounds=2
label=""
only=".*"
modes_only=".*"
min_time=1
out="$root/results/bench"
while (($#)); do
  case "$1" in
    --rounds) rounds="$2"; shift 2 ;;
    --label) label="$2"; shift 2 ;;
    --only) only="$2"; shift 2 ;;
    --modes) modes_only="$2"; shift 2 ;;
    --min-time) min_time="$2"; shift 2 ;;
    --out-dir) out="$2"; shift 2 ;;
    *) echo "usage: $0 [--rounds N] [--label TEXT] [--only POLICY_REGEX] [--modes MODE_REGEX] [--out-dir DIR] [--min-time SECONDS]" >&2; exit 2 ;;
  esac
done
bench="$root/build/difftop_bench"
[[ -x "$bench" ]] || { echo "$bench is missing: cmake --build build --target difftop_bench" >&2; exit 1; }
peer_python=/usr/bin/python3
openblas=/usr/lib/x86_64-linux-gnu/openblas-openmp
mkdir -p "$out"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

commit="$(git -C "$root" rev-parse --short HEAD)$(git -C "$root" diff --quiet HEAD -- . || echo '+uncommitted')"
load_start="$(cut -d' ' -f1-3 /proc/loadavg)"
started="$(date -u +%Y-%m-%dT%H:%MZ)"
ours_cmd="build/difftop_bench --benchmark_filter='^train_step/<policy>_<obs>/' --benchmark_min_time=$min_time --benchmark_format=json"
peer_cmd="env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE LD_LIBRARY_PATH=$openblas $peer_python bench/peers/torch_train_step.py --policy <policy> --obs <obs> --threads <n> --warmup 1 --reps 2 --min-time $min_time"

policies=(bc bc_rnn residual ibc diffusion difftop)
modes=(state rgb pointcloud)
for ((r = 1; r <= rounds; ++r)); do
  for p in "${policies[@]}"; do
    [[ "$p" =~ ^($only)$ ]] || continue
    for o in "${modes[@]}"; do
      [[ "$o" =~ ^($modes_only)$ ]] || continue
      echo "round $r: $p $o" >&2
      "$bench" --benchmark_filter="^train_step/${p}_${o}/" --benchmark_min_time="$min_time" \
        --benchmark_format=json > "$work/ours_${r}_${p}_${o}.json"
      for n in 1 2; do
        (cd "$root" && env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE LD_LIBRARY_PATH="$openblas" "$peer_python" \
          bench/peers/torch_train_step.py --policy "$p" --obs "$o" --threads "$n" --warmup 1 --reps 2 \
          --min-time "$min_time") >> "$work/peer.jsonl"
      done
    done
  done
done
load_end="$(cut -d' ' -f1-3 /proc/loadavg)"

"$peer_python" - "$work" "$out" "$commit" "$started" "$load_start" "$load_end" "$label" "$ours_cmd" "$peer_cmd" \
  "$rounds" <<'EOF'
import glob, json, os, platform, sys
work, out, commit, started, load_start, load_end, label, ours_cmd, peer_cmd, rounds = sys.argv[1:]
ours, runs = {}, []
for path in sorted(glob.glob(os.path.join(work, "ours_*.json"))):
    with open(path) as f:
        doc = json.load(f)
    runs.append(doc)
    for b in doc["benchmarks"]:
        name = b["name"].replace("/manual_time", "")
        prev = ours.get(name)
        if prev is None or b["ms/step_min"] < prev["ms/step_min"]:
            ours[name] = b
peer, blas = {}, None
with open(os.path.join(work, "peer.jsonl")) as f:
    lines = [json.loads(l) for l in f if l.strip()]
for l in lines:
    if "blas" in l and blas is None:
        blas = l["blas"]
    if "name" in l and (l["name"] not in peer or l["ms_min"] < peer[l["name"]]["ms_min"]):
        peer[l["name"]] = l
with open(os.path.join(out, "train_step.json"), "w") as f:
    json.dump(runs, f, indent=1)
with open(os.path.join(out, "train_step_peer.jsonl"), "w") as f:
    f.writelines(json.dumps(l) + "\n" for l in lines)
cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), "?")
title = "# Training step: ours against the PyTorch peer" + (f" ({label})" if label else "")
md = [title, "",
      f"Commit {commit}, {started}, {os.cpu_count()} x {cpu}. Load average at the start {load_start}, at the end "
      f"{load_end}. Written by scripts/train_step_table.sh (rounds: {rounds}; ours and the peer alternating row "
      "by row; each figure the fastest step over the rounds).", "",
      f"- ours: `{ours_cmd}` (fastest step of each run, ms/step_min; bench/train_step_bench.cc)",
      f"- peer: `{peer_cmd}` (fastest step of each run; bench/peers/torch_train_step.py)",
      f"- peer BLAS: torch {blas['torch'] if blas else '?'}, loaded: {', '.join(blas['loaded']) if blas else '?'}",
      "- peer/ours > 1: ours is faster. GFLOP/s: FLOP/step (docs/benchmarks.md) / our fastest step.",
      "- difftop: the peer is not Theseus (not in Debian) but the same networks in torch with the solve as 10 "
      "unrolled LM iterations (fixed damping, forward-mode Jacobian, backprop through the iterations); ours: "
      "Ceres LM and the implicit backward. Its FLOP/step counts the solver's network products only.",
      "- The figures are wall clock: with other load on the machine, the 2-thread rows (the peer's above all: "
      "libgomp's threads spin-wait for cores other processes hold) measure the contention more than the code.",
      "",
      "| policy | obs | threads | ours ms | peer ms | peer / ours | our GFLOP/s | FLOP/step | batch |",
      "|---|---|---|---|---|---|---|---|---|"]
def order(name):
    policy, obs = name.split("/")[1].rsplit("_", 1)
    return (["bc", "bc_rnn", "residual", "ibc", "diffusion", "difftop"].index(policy),
            ["state", "rgb", "pointcloud"].index(obs), name)
for name in sorted(ours, key=order):
    b = ours[name]
    policy, obs = name.split("/")[1].rsplit("_", 1)
    threads = name.split("threads:")[1]
    p = peer.get(name)
    peer_ms = f"{p['ms_min']:.1f}" if p else "-"
    ratio = f"{p['ms_min'] / b['ms/step_min']:.2f}" if p else "-"
    gflops = b["FLOP/step"] / b["ms/step_min"] * 1e-6
    md.append(f"| {policy} | {obs} | {threads} | {b['ms/step_min']:.1f} | {peer_ms} | {ratio} | {gflops:.1f} | "
              f"{b['FLOP/step'] / 1e9:.3g} G | {int(b['batch'])} |")
with open(os.path.join(out, "train_step.md"), "w") as f:
    f.write("\n".join(md) + "\n")
print("\n".join(md))
EOF
