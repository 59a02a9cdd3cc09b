#!/usr/bin/env python3
"""Copies a suite run's tables from <dir>/table.md (written by `difftop bench` / `difftop report`) into
README.md, so no result in the README is typed by hand.

The tables go between the markers <!-- results-table:<name>:begin --> and <!-- results-table:<name>:end -->,
<name> the directory's base name (e.g. results/standard -> standard): the headline (`success_once`, mean
over training seeds with its interval over seeds and the validation column), `success_at_end`, the task
metrics and the paired differences (of both success definitions), each under its heading from table.md,
and the partial line if the run is unfinished.
  scripts/readme_results_table.py results/standard            # rewrites README.md in place
  scripts/readme_results_table.py results/standard --print    # prints the block only
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from readme_bench_table import ROOT, write_between_markers  # noqa: E402

SECTIONS = ("Success (`success_once`), mean over training seeds",
            "Success (`success_at_end`), mean over training seeds",
            "Task metrics",
            "Paired differences",
            "Paired differences (`success_at_end`)")


def sections(text):
    """{heading: [lines]} of the '## ' sections of a table.md."""
    out, current = {}, None
    for line in text.splitlines():
        if line.startswith("## "):
            current = line[3:].strip()
            out[current] = []
        elif current is not None:
            out[current].append(line)
    return out


def block(run_dir):
    path = os.path.join(run_dir, "table.md")
    if not os.path.exists(path):
        sys.exit(f"{path} is missing: run `difftop report {run_dir}` first")
    text = open(path).read()
    found = sections(text)
    lines = [f"From `{os.path.relpath(path, ROOT)}` (scripts/readme_results_table.py {os.path.relpath(run_dir, ROOT)}).", ""]
    partial = [l for l in text.splitlines() if l.startswith("- **Partial**")]
    if partial:
        lines += [partial[0].lstrip("- "), ""]
    for heading in SECTIONS:
        if heading not in found:
            continue
        # The section's tables only (its explanatory paragraphs stay in table.md).
        table = [l for l in found[heading] if l.startswith("|")]
        if table:
            lines += [f"#### {heading}", ""] + table + [""]
    return "\n".join(lines).rstrip() + "\n"


def main():
    args = [a for a in sys.argv[1:] if a != "--print"]
    if len(args) != 1:
        sys.exit(__doc__)
    run_dir = os.path.abspath(args[0])
    text = block(run_dir)
    if "--print" in sys.argv:
        print(text, end="")
        return
    name = os.path.basename(run_dir.rstrip("/"))
    write_between_markers(f"<!-- results-table:{name}:begin -->", f"<!-- results-table:{name}:end -->", text)
    print(f"README.md: {name}'s tables rewritten from {os.path.relpath(run_dir, ROOT)}/table.md")


if __name__ == "__main__":
    main()
