#!/usr/bin/env python3
"""Prints the before / after table of the training-step benchmarks as markdown: ms per step of every
train_step/<policy>_<obs>/threads:<n> row in two Google Benchmark JSON files (our runs of two commits)
and their ratio. A row's figure is ms/step_min (the fastest step) where the file has it, else ms/step
(the mean; older commits' benchmark had only that, which favours the after column slightly less).
With PEER.jsonl (scripts/train_step_table.sh's train_step_peer.jsonl) the table also has the peer's fastest
step and peer / after (above 1: ours is faster).
  scripts/train_step_before_after.py BEFORE.json AFTER.json [PEER.jsonl]"""
import json, sys


def entries(path):
    """{(row, threads): the fastest run's benchmark dict} of a train_step/ Google Benchmark JSON file, and
    its context. row is <policy>_<obs>, threads a string ("1"); fastest by ms/step_min where present, else
    ms/step."""
    runs = json.load(open(path))
    runs = runs if isinstance(runs, list) else [runs]
    out = {}
    for r in runs:
        for b in r['benchmarks']:
            parts = b['name'].split('/')  # train_step/<policy>_<obs>/threads:<n>[/manual_time]
            if parts[0] != 'train_step' or b.get('run_type') == 'aggregate':
                continue
            key = (parts[1], parts[2].split(':')[1])
            if key not in out or step_ms(b) < step_ms(out[key]):
                out[key] = b
    return out, runs[0]['context']


def step_ms(b):
    """A train_step/ benchmark's ms per step: ms/step_min (the fastest step) where present, else ms/step."""
    return b.get('ms/step_min', b['ms/step'])


def rows(path):
    """{(row, threads): ms per step} of a train_step/ Google Benchmark JSON file (entries), and its context."""
    found, context = entries(path)
    return {k: step_ms(b) for k, b in found.items()}, context


def peer_rows(path):
    """{(row, threads): the peer's fastest ms per step} of scripts/train_step_table.sh's train_step_peer.jsonl."""
    peer = {}
    for line in open(path):
        d = json.loads(line)
        if 'name' in d:
            parts = d['name'].split('/')
            key = (parts[1], parts[2].split(':')[1])
            peer[key] = min(peer.get(key, float('inf')), d['ms_min'])
    return peer


def main():
    before, bctx = rows(sys.argv[1])
    after, actx = rows(sys.argv[2])
    peer = peer_rows(sys.argv[3]) if len(sys.argv) > 3 else {}
    print(f'before: {bctx["executable"]}, {bctx["date"]}, load {bctx["load_avg"]}')
    print(f'after: {actx["executable"]}, {actx["date"]}, load {actx["load_avg"]}\n')
    cols = '| row | threads | before ms | after ms | before / after |' + (' peer ms | peer / after |' if peer else '')
    print(cols)
    print('|---' * (cols.count('|') - 1) + '|')
    for k in sorted(after):
        if k in before:
            line = f'| {k[0]} | {k[1]} | {before[k]:.1f} | {after[k]:.1f} | {before[k] / after[k]:.2f} |'
            if peer:
                line += f' {peer[k]:.1f} | {peer[k] / after[k]:.2f} |' if k in peer else ' - | - |'
            print(line)


if __name__ == '__main__':
    main()
