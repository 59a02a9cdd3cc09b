#!/usr/bin/env bash
# Kill / resume soak: runs a suite once uninterrupted, then N times killed with SIGKILL (the runner and
# its workers, as the OOM killer or a lost machine would) at a random moment and finished with
# `--resume`, and checks that every resumed run's episodes.jsonl and table.md are byte-identical to the
# uninterrupted run's. Prints one line per round and the count; exits 1 on any difference.
#   scripts/kill_resume_soak.sh [rounds (default 50)] [suite (default tests/data/suites/tiny.yaml)]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
rounds="${1:-50}"
suite="${2:-$root/tests/data/suites/tiny.yaml}"
difftop="$root/build/difftop"
work="$(mktemp -d "${TMPDIR:-/tmp}/difftop_soak.XXXXXX")"
trap 'rm -rf "$work"' EXIT

start=$(date +%s.%N)
"$difftop" bench --suite "$suite" --out "$work/ref" --workers 2 --quiet >/dev/null
full=$(echo "$(date +%s.%N) - $start" | bc)
echo "soak: uninterrupted run of $(basename "$suite") took ${full}s; $rounds killed rounds follow"

same=0
unfinished=0
for ((i = 1; i <= rounds; i++)); do
  out="$work/run$i"
  delay=$(awk -v seed="$i" -v t="$full" 'BEGIN { srand(seed); printf "%.2f", 0.05 + rand() * t }')
  setsid "$difftop" bench --suite "$suite" --out "$out" --workers 2 --quiet >/dev/null 2>&1 &
  pid=$!
  sleep "$delay"
  kill -KILL -- "-$pid" 2>/dev/null || true  # the whole process group: runner and workers
  wait "$pid" 2>/dev/null || true
  state="unfinished"
  if [[ -e "$out/table.md" ]]; then state="already finished"; fi
  resumes=0
  until "$difftop" bench --suite "$suite" --out "$out" --workers 2 --resume --quiet >/dev/null 2>"$out.err"; do
    resumes=$((resumes + 1))
    if ((resumes > 3)); then echo "round $i: --resume failed 4 times: $(tail -1 "$out.err")"; exit 1; fi
  done
  if cmp -s "$work/ref/episodes.jsonl" "$out/episodes.jsonl" && cmp -s "$work/ref/table.md" "$out/table.md"; then
    same=$((same + 1))
    if [[ $state == unfinished ]]; then unfinished=$((unfinished + 1)); fi
    echo "round $i: killed after ${delay}s ($state), resumed: identical"
  else
    echo "round $i: killed after ${delay}s, resumed: DIFFERENT (kept in $out)"
    trap - EXIT
    exit 1
  fi
  rm -rf "$out" "$out.err"
done
echo "soak: $same of $rounds killed-and-resumed runs identical to the uninterrupted one ($unfinished of them killed before they finished)"
