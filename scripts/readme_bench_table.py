#!/usr/bin/env python3
"""Rebuilds the README's microbenchmark table from results/bench/*.json (scripts/run_benchmarks.sh).

The table lies between the markers <!-- bench-table:begin --> and <!-- bench-table:end --> in README.md;
every figure is the mean of the JSON's repetitions, nothing is typed by hand.
  scripts/readme_bench_table.py            # rewrites README.md in place
  scripts/readme_bench_table.py --print    # prints the table only
"""
import json
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BENCH = os.path.join(ROOT, "results", "bench")
BEGIN, END = "<!-- bench-table:begin -->", "<!-- bench-table:end -->"

# Reference figures quoted beside a benchmark: the Theseus peer measured on this machine kind (README,
# docs/method.md) and the performance goals the project set itself.
REFERENCES = {
    "theseus_problem/solve_implicit_backward": "Theseus 108-157 ms; goal 1.7 ms",
    "theseus_problem/solve_forward_only": "Theseus 76 ms",
    "theseus_problem/solve_unroll_backward": "Theseus 201 ms",
    "control_step/rgbd_84x84_pointcloud_1024": "goal: >= 300 steps/s",
}


def means(group):
    path = os.path.join(BENCH, group + ".json")
    if not os.path.exists(path):
        sys.exit(f"{path} is missing: run scripts/run_benchmarks.sh first")
    with open(path) as f:
        data = json.load(f)
    return {b["run_name"]: b for b in data["benchmarks"] if b.get("aggregate_name") == "mean"}


def time(b):
    return f"{b['real_time']:.3g} {b['time_unit']}"


def rows():
    out = []
    for name, b in means("physics_step").items():
        out.append((name, f"{time(b)} per 240 Hz step ({b['steps_per_s'] / 1000:.1f}k steps/s)",
                    "11-25 us for 10 bodies, measured earlier on this machine kind"))
    for name, b in means("control_step").items():
        out.append((name, f"{time(b)} per 10 Hz control step ({b['steps_per_s']:.0f} steps/s)", ""))
    for name, b in means("render").items():
        out.append((name, f"{time(b)} wall ({b['cpu_time']:.3g} {b['time_unit']} CPU)", "llvmpipe, EGL surfaceless"))
    for name, b in means("pointcloud").items():
        out.append((name, time(b), "PCL FPS reference" if "pcl" in name else ""))
    for name, b in means("mlp").items():
        rate = b.get("GFLOP/s", b.get("GFLOPs"))
        ref = "libtorch 1.13: 45-84 us on this machine kind" if "fwd_bwd_batch1" in name else ""
        if "gemm_256x256/eigen" in name:
            ref = "Eigen's GEMM, repacks W per product"
        out.append((name, time(b) + (f" ({rate:.0f} GFLOP/s)" if rate else ""), ref))
    for name, b in means("encoder").items():
        out.append((name, f"{time(b)} per batch of 64 ({b['samples/s']:.0f} samples/s)", ""))
    for name, b in means("theseus_problem").items():
        rate = f" ({b['solve_GFLOPs']:.0f} GFLOP/s)" if "solve_GFLOPs" in b else ""
        out.append((name, time(b) + rate, ""))
    for name, b in means("difftop_solver").items():
        if "problems_per_s" in b:
            out.append((name, f"{time(b)} per batch of 64 ({b['problems_per_s']:.0f} problems/s)", ""))
        else:
            out.append((name, f"{time(b)} ({b['solve_GFLOPs']:.0f} GFLOP/s)", ""))
    for name, b in means("policy").items():
        out.append((name, time(b), ""))
    lines = ["| benchmark (`--benchmark_filter=`) | figure | reference |", "|---|---|---|"]
    for name, figure, ref in out:
        lines.append(f"| `{name}` | {figure} | {REFERENCES.get(name, ref)} |")
    return "\n".join(lines)


def write_between_markers(begin, end, text):
    """Replaces what lies between the markers `begin` and `end` in README.md by `text` (also used by
    scripts/readme_results_table.py)."""
    readme = os.path.join(ROOT, "README.md")
    with open(readme) as f:
        content = f.read()
    if begin not in content or end not in content:
        sys.exit(f"README.md lacks the markers {begin} / {end}: add them where the table belongs")
    head, rest = content.split(begin, 1)
    _, tail = rest.split(end, 1)
    with open(readme, "w") as f:
        f.write(head + begin + "\n" + text.rstrip("\n") + "\n" + end + tail)


def main():
    table = rows()
    if "--print" in sys.argv:
        print(table)
        return
    write_between_markers(BEGIN, END, table)


if __name__ == "__main__":
    main()
