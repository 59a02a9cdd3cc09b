#!/usr/bin/env python3
"""Prints the evaluations of `difftop rl` runs as a markdown table: one row per evaluation step (every
`--every` environment steps), one column per run (eval return / success at end / success once).

    scripts/rl_eval_table.py results/rl/cartpole_swingup_tdmpc_state_s0 [more run dirs] [--every 10000]
"""
import argparse
import json
import os


def evaluations(run_dir):
    out = {}
    with open(os.path.join(run_dir, "train_log.jsonl")) as f:
        for line in f:
            d = json.loads(line)
            if "eval_return" in d:
                out[d["env_step"]] = d
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--every", type=int, default=10000)
    args = ap.parse_args()
    runs = [(os.path.basename(os.path.normpath(r)), evaluations(r)) for r in args.runs]
    steps = sorted({s for _, ev in runs for s in ev if s % args.every == 0})
    print("| env steps | " + " | ".join(f"{name}: return / success at end / once" for name, _ in runs) + " |")
    print("|---|" + "---|" * len(runs))
    for s in steps:
        cells = []
        for _, ev in runs:
            d = ev.get(s)
            cells.append("-" if d is None else
                         f"{d['eval_return']:.1f} / {d['eval_success']:.1f} / {d['eval_success_once']:.1f}")
        print(f"| {s} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
