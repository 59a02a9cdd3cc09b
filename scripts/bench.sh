#!/usr/bin/env bash
# The main job: installs missing Debian packages, builds Release into build/, then runs the default
# benchmark suite (tasks/suites/quick.yaml): demonstrations, training and evaluation of every cell, and
# prints the table (also written to out/quick/; the committed reference run is results/quick/, made with
# --out results/quick). Extra arguments go to `difftop bench`, e.g.
#   scripts/bench.sh --suite standard --workers 2 --resume
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/setup.sh"
cd "$root"
exec "$root/build/difftop" bench "$@"
