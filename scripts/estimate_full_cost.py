#!/usr/bin/env python3
"""Estimates the worker time of tasks/suites/full.yaml from measured cells (README: "cost of the full
suite"). Inputs: the timing.json of finished suite runs (default: results/baselines and
results/observations). Per (policy kind or entry name, observation mode) it takes the measured seconds
per training step and per evaluation episode-step, scales them to full's training lengths (each
policy's config) and 100 evaluation episodes, and sums over full's cells (5 tasks x 3 modes x 11
policies x 3 seeds). A policy measured only under state gets, under rgb / pointcloud, its state step
time plus k times what the encoder adds to a BC step in that mode (BC's measured difference), with k the
number of observation frames the policy encodes per sample relative to BC's 2 (bc_rnn: 10 frames, k 5;
DiffTOP also encodes its 3 latent-consistency targets, forward only: k 2; the others 1). Prints the
inputs and the result.
With --speedup BEFORE.json AFTER.json (Google Benchmark JSON of the train_step/ group, e.g. the committed
results/bench/train_step_before.json and train_step.json), every measured step time is first scaled by
AFTER / BEFORE of its (policy kind, observation mode) at one thread (the suites ran one thread per
worker): an estimate of what the suites' steps cost with the newer code, without rerunning them.
With --floor BEFORE.json AFTER.json GEMM.json instead, every step time is scaled by FLOOR / BEFORE, FLOOR
the (policy, mode) row's FLOPs at the best one-thread f32 GEMM rate of GEMM.json (AFTER.json gives the
FLOP counts; scripts/train_step_ceiling.py): a bound, what the suite would cost if every training step
ran at GEMM speed with the same arithmetic.
With --slurm NODES CORES (NODES a comma-separated list, e.g. 1,4,16), it also prints the wall time of
the suite submitted with `difftop bench --launcher slurm --cpus-per-task 1` to NODES nodes of CORES
cores (apps/slurm_launcher.h): the base cells' array (level 0), then, after all of it, the dependents'
(level 1), each task taking the next free core in suite order; the demonstrations are left out.
  scripts/estimate_full_cost.py [--speedup BEFORE.json AFTER.json | --floor BEFORE.json AFTER.json GEMM.json] [--slurm NODES CORES] [results/<suite> ...]"""
import json, sys, os, statistics, yaml

root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
args = sys.argv[1:]
speedup = None
if args[:1] == ['--speedup']:
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from train_step_before_after import rows  # the same reading of the train_step/ JSON

    def step_ms(path):  # {(policy kind, obs mode): ms} at one thread
        return {tuple(row.rsplit('_', 1)): ms for (row, threads), ms in rows(path)[0].items() if threads == '1'}
    before, after = step_ms(args[1]), step_ms(args[2])
    speedup = {k: after[k] / before[k] for k in before if k in after}
    print('step time after / before at one thread:', {f'{k[0]}_{k[1]}': round(v, 3) for k, v in sorted(speedup.items())})
    args = args[3:]
elif args[:1] == ['--floor']:
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from train_step_before_after import rows
    from train_step_ceiling import floors
    before = {tuple(row.rsplit('_', 1)): ms for (row, threads), ms in rows(args[1])[0].items() if threads == '1'}
    floor = {tuple(row.rsplit('_', 1)): ms for (row, threads), ms in floors(args[2], args[3]).items() if threads == '1'}
    speedup = {k: floor[k] / before[k] for k in before if k in floor}
    print('step time at the GEMM floor / before at one thread:',
          {f'{k[0]}_{k[1]}': round(v, 3) for k, v in sorted(speedup.items())})
    args = args[4:]
slurm = None
if args[:1] == ['--slurm']:
    slurm = ([int(n) for n in args[1].split(',')], int(args[2]))
    args = args[3:]
dirs = args or [os.path.join(root, 'results', d) for d in ('baselines', 'observations')]
steps_full = {'bc': 3000, 'bc_rnn': 3000, 'diffusion': 20000, 'ibc': 2000, 'ibc+diffusion': 2000,
              'residual+bc': 3000, 'residual+bc_rnn': 3000, 'residual+diffusion': 3000,
              'difftop+bc': 1000, 'difftop+bc_rnn': 1000, 'difftop+diffusion': 1000}
# Check the training lengths against the shipped configs.
for name, cfg in (('bc', 'baselines/configs/bc.yaml'), ('bc_rnn', 'baselines/configs/bc_rnn.yaml'),
                  ('diffusion', 'baselines/configs/diffusion.yaml'), ('ibc', 'baselines/configs/ibc.yaml'),
                  ('residual+bc', 'baselines/configs/residual.yaml'), ('difftop+bc', 'policy/configs/difftop.yaml')):
    got = yaml.safe_load(open(os.path.join(root, cfg)))['train']['steps']
    assert got == steps_full[name], (name, got)
train, evals = {}, {}
episode_steps = {}
for d in dirs:
    t = json.load(open(os.path.join(d, 'timing.json')))
    for c in t['cells']:
        if c['status'] != 'ok':
            continue
        key = (c['policy'], c['obs'])
        scale = 1.0
        if speedup is not None:
            kind = c.get('policy_kind') or c['policy'].split('+')[0]
            scale = speedup[(kind, c['obs'])]
        train.setdefault(key, []).append(c['train_s'] / c['train_steps'] * scale)
        evals.setdefault((c['policy'], c['obs'], c['task']), []).append(c['eval_s'] / c['eval_episodes'])
med = {k: statistics.median(v) for k, v in train.items()}
ev = {k: statistics.median(v) for k, v in evals.items()}
extra = {m: med[('bc', m)] - med[('bc', 'state')] for m in ('rgb', 'pointcloud') if ('bc', m) in med}
frames = {'bc_rnn': 5, 'residual+bc_rnn': 5, 'difftop+bc_rnn': 2, 'difftop+bc': 2, 'difftop+diffusion': 2}
print('measured seconds per training step (median over cells):')
for k in sorted(med):
    print(f'  {k[0]:>20s} {k[1]:>10s} {med[k]:.4f}')
print('encoder time a BC step adds over state (s):', {m: round(r, 3) for m, r in extra.items()})
tasks = ['lift_cube', 'stack_cube', 'peg_insertion', 'open_drawer', 'push_t']
total_train = total_eval = 0.0
missing = set()
cell_seconds = {}  # (policy, mode) -> seconds of one cell (training + 100 evaluation episodes)
for p, n in steps_full.items():
    for m in ('state', 'rgb', 'pointcloud'):
        s = med.get((p, m))
        if s is None:
            s = med[(p, 'state')] + frames.get(p, 1) * extra[m]
            missing.add((p, m))
        total_train += 3 * len(tasks) * n * s
        # Evaluation: measured seconds per episode on lift_cube / push_t (state), the mean of the two for
        # the other tasks, x 100 episodes (image and point-cloud rendering add ~1 ms per step: ignored).
        e = [ev[(p, 'state', t)] for t in ('lift_cube', 'push_t') if (p, 'state', t) in ev]
        total_eval += 3 * len(tasks) * 100 * statistics.mean(e)
        cell_seconds[(p, m)] = n * s + 100 * statistics.mean(e)
print(f'extrapolated from state: {len(missing)} of 33 (policy, mode) pairs')
print(f'training: {total_train / 3600:.0f} h, evaluation: {total_eval / 3600:.1f} h of worker time '
      f'(measured on 2 shared cores with 2 workers) for {3 * len(tasks) * 3 * len(steps_full)} cells')

if slurm is not None:
    import heapq
    base_of = {'ibc+diffusion': 'diffusion', 'residual+bc': 'bc', 'residual+bc_rnn': 'bc_rnn', 'difftop+bc': 'bc',
               'residual+diffusion': 'diffusion', 'difftop+bc_rnn': 'bc_rnn', 'difftop+diffusion': 'diffusion'}
    modes = ('state', 'rgb', 'pointcloud')
    # Array order: suite order (task, mode, policy entry, seed) within each level.
    levels = [[cell_seconds[(p, m)] for t in tasks for m in modes for p in steps_full for seed in range(3)
               if (p in base_of) == (level == 1)] for level in (0, 1)]
    chain = max(cell_seconds[(p, m)] + cell_seconds[(base_of[p], m)] for p in base_of for m in modes)
    longest = max(cell_seconds.items(), key=lambda kv: kv[1])
    print(f'longest cell: {longest[0][0]} ({longest[0][1]}) {longest[1] / 3600:.1f} h; longest base + dependent: '
          f'{chain / 3600:.1f} h; cells per level: {len(levels[0])}, {len(levels[1])}')

    def makespan(durations, slots):
        free = [0.0] * slots
        for d in durations:
            heapq.heappush(free, heapq.heappop(free) + d)
        return max(free)
    nodes, cores = slurm
    for n in nodes:
        wall = sum(makespan(level, n * cores) for level in levels)
        print(f'slurm, {n} node(s) x {cores} cores: wall {wall / 3600:.1f} h '
              f'(level 0 {makespan(levels[0], n * cores) / 3600:.1f} h + level 1 {makespan(levels[1], n * cores) / 3600:.1f} h; '
              f'{(total_train + total_eval) / 3600 / (n * cores):.1f} h if perfectly packed)')
