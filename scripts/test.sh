#!/usr/bin/env bash
# The whole test suite: installs missing Debian packages, builds Release into build/, runs every test
# (unit and the labelled, bounded learning checks). Extra arguments go to ctest, e.g. -L unit.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/setup.sh"
cd "$root/build"
ctest --output-on-failure -j "${DIFFTOP_TEST_JOBS:-$(nproc)}" --timeout 1200 "$@"
