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
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from train_step_before_after import entries, peer_rows, step_ms  # the same reading of the runs' files


def best_gemm_rate(gemm_path):
    """(GFLOP/s, row name) of the fastest one-thread f32 GEMM shape in a gemm/ benchmark JSON, and its
    context."""
    runs = json.load(open(gemm_path))
    runs = runs if isinstance(runs, list) else [runs]
    # Single runs, or the medians of repeated ones (never their stddev / cv rows).
    rates = {b['name']: b['GFLOP/s'] for r in runs for b in r['benchmarks']
             if b['name'].startswith('gemm/f32') and 'GFLOP/s' in b and b.get('aggregate_name', 'median') == 'median'}
    if not rates:
        sys.exit(f'{gemm_path}: no gemm/f32* rows with a GFLOP/s counter')
    name = max(rates, key=rates.get)
    return rates[name], name, runs[0]['context']


def floor_ms(flop, threads, rate):
    """The time of `flop` FLOPs at `threads` x `rate` GFLOP/s, in ms."""
    return flop / (rate * 1e9 * int(threads)) * 1e3


def floors(train_step_path, gemm_path):
    """{(<policy>_<obs>, threads): floor ms} of a train_step/ JSON (threads a string, as entries())."""
    rate = best_gemm_rate(gemm_path)[0]
    return {k: floor_ms(b['FLOP/step'], k[1], rate) for k, b in entries(train_step_path)[0].items()}


def main():
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    ours, ctx = entries(sys.argv[1])
    peer = peer_rows(sys.argv[2])
    best, best_name, gctx = best_gemm_rate(sys.argv[3])
    print(f'ours: {ctx["executable"]}, {ctx["date"]}; GEMM: {gctx["date"]}, best f32 rate {best:.1f} GFLOP/s '
          f'({best_name}), one thread\n')
    print('| row | threads | GFLOP/step | floor ms | ours ms | ours / floor | peer ms | peer / ours | '
          'ceiling of peer / ours (peer / floor) |')
    print('|---' * 9 + '|')
    for (row, threads), b in sorted(ours.items()):
        ms, flop = step_ms(b), b['FLOP/step']
        floor = floor_ms(flop, threads, best)
        p = peer.get((row, threads))
        cells = [row, threads, f'{flop / 1e9:.3g}', f'{floor:.2f}', f'{ms:.1f}', f'{ms / floor:.2f}']
        cells += [f'{p:.1f}', f'{p / ms:.2f}', f'{p / floor:.2f}'] if p else ['-'] * 3
        print('| ' + ' | '.join(cells) + ' |')


if __name__ == '__main__':
    main()
