#!/usr/bin/env python3
"""Prints, as markdown, how far each training-step row can go against its PyTorch peer: the row's FLOPs
at the machine's best measured f32 GEMM rate (the floor, the fastest any implementation of the same
arithmetic can be at that rate; with n threads, n times the one-thread rate: perfect scaling), our step
and the peer's against it, and the ceiling of the peer / ours ratio (peer ms / floor ms): a goal of "k
times faster than the peer" is out of reach on a row whose ceiling is below k without doing less
arithmetic than the peer.

  scripts/train_step_ceiling.py TRAIN_STEP.json TRAIN_STEP_PEER.jsonl GEMM.json

TRAIN_STEP.json: `difftop_bench --benchmark_filter='^train_step/'` JSON (FLOP/step and ms/step_min per
row, bench/train_step_bench.cc); TRAIN_STEP_PEER.jsonl: scripts/train_step_table.sh's peer lines (ms_min);
GEMM.json: `difftop_bench --benchmark_filter='gemm/'` JSON (GFLOP/s per shape, bench/gemm_bench.cc)."""
import json
import sys


def benchmarks(path):
    runs = json.load(open(path))
    runs = runs if isinstance(runs, list) else [runs]
    return [b for r in runs for b in r['benchmarks']], runs[0]['context']


def best_gemm_rate(gemm_path):
    """(GFLOP/s, row name) of the fastest one-thread f32 GEMM shape in a gemm/ benchmark JSON."""
    gemm, _ = benchmarks(gemm_path)
    # Single runs, or the medians of repeated ones (never their stddev / cv rows).
    rates = {b['name']: b['GFLOP/s'] for b in gemm if b['name'].startswith('gemm/f32') and 'GFLOP/s' in b
             and b.get('aggregate_name', 'median') == 'median'}
    if not rates:
        sys.exit(f'{gemm_path}: no gemm/f32* rows with a GFLOP/s counter')
    name = max(rates, key=rates.get)
    return rates[name], name


def step_rows(train_step_path):
    """{(<policy>_<obs>, threads): (fastest ms per step, FLOP per step)} of a train_step/ JSON."""
    ours, _ = benchmarks(train_step_path)
    rows = {}
    for b in ours:
        parts = b['name'].split('/')  # train_step/<policy>_<obs>/threads:<n>[/manual_time]
        if parts[0] != 'train_step' or b.get('run_type') == 'aggregate':
            continue
        key = (parts[1], int(parts[2].split(':')[1]))
        ms = b.get('ms/step_min', b['ms/step'])
        if key not in rows or ms < rows[key][0]:
            rows[key] = (ms, b['FLOP/step'])
    return rows


def floors(train_step_path, gemm_path):
    """{(<policy>_<obs>, threads): floor ms} (the row's FLOPs at threads x the best GEMM rate)."""
    best, _ = best_gemm_rate(gemm_path)
    return {k: flop / (best * 1e9 * k[1]) * 1e3 for k, (ms, flop) in step_rows(train_step_path).items()}


def main():
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    _, ctx = benchmarks(sys.argv[1])
    _, gctx = benchmarks(sys.argv[3])
    best, best_name = best_gemm_rate(sys.argv[3])
    rows = step_rows(sys.argv[1])
    floor_of = floors(sys.argv[1], sys.argv[3])
    peer = {}
    for line in open(sys.argv[2]):
        d = json.loads(line)
        if 'name' in d:
            parts = d['name'].split('/')
            key = (parts[1], int(parts[2].split(':')[1]))
            peer[key] = min(peer.get(key, float('inf')), d['ms_min'])
    print(f'ours: {ctx["executable"]}, {ctx["date"]}; GEMM: {gctx["date"]}, best f32 rate {best:.1f} GFLOP/s '
          f'({best_name}), one thread\n')
    print('| row | threads | GFLOP/step | floor ms | ours ms | ours / floor | peer ms | peer / ours | '
          'ceiling of peer / ours (peer / floor) |')
    print('|---' * 9 + '|')
    for (row, threads), (ms, flop) in sorted(rows.items()):
        floor = floor_of[(row, threads)]
        p = peer.get((row, threads))
        cells = [row, str(threads), f'{flop / 1e9:.3g}', f'{floor:.2f}', f'{ms:.1f}', f'{ms / floor:.2f}']
        cells += [f'{p:.1f}', f'{p / ms:.2f}', f'{p / floor:.2f}'] if p else ['-'] * 3
        print('| ' + ' | '.join(cells) + ' |')


if __name__ == '__main__':
    main()
