#pragma once
/// One cell of an RL suite (apps/suite.h: a suite with an `rl:` section): a `difftop rl` run of the cell's
/// agent on its task, observation mode and seed, then a final evaluation of the final agent on the task's
/// test seeds. apps/runner.h runs it in a worker like an imitation cell (RunCell dispatches here), with
/// the same result.json, so --workers, --resume, --cell, --status and the Slurm launcher treat both alike.
///
///   const CellResult r = RunRlCell("out/rl_quick", spec, /*progress=*/false);
///
/// The run: `difftop rl --task <task_path> --agent <policy_kind> --obs <obs> --steps <steps> --seed
/// <train_seed> --config <policy_config> --set <each of spec.set> --threads <the worker's>
/// --final-eval-episodes <eval_episodes> --out <out>/cells/<id>/checkpoint`, called in the worker's
/// process, plus `--resume` when the run directory holds a checkpoint (an unfinished run kept by the
/// runner: PrepareCellDir in apps/runner.h), so a killed bench resumes its RL cells mid-run; the loop is
/// deterministic (rl/online_loop.h), so a resumed cell gives the uninterrupted run's result.
///
/// The run directory (`checkpoint/`) holds what `difftop rl` writes: train_log.jsonl (one line per
/// episode, with the evaluations on validation seeds: the report's curves and return-at-step table),
/// config.yaml, task.yaml, eval.json (the final test-seed evaluation), checkpoint.h5 and buffer_<step>.h5
/// (not committed under results/). result.json's episodes are eval.json's, as EpisodeRecords: the
/// success flags, the episode's length in control steps, its return as metric "return", and the mean
/// compute per action of the final evaluation; its train summary holds the environment steps and the
/// first and last model losses of the log, train_s the loop's wall time (earlier attempts included),
/// eval_s the final evaluation's.

#include <string>
#include <vector>

#include "apps/runner.h"
#include "apps/suite.h"

namespace difftop {

/// <run_dir>/eval.json: the final evaluation on test seeds (`difftop rl --final-eval-episodes`).
std::string RlEvalPath(const std::string& run_dir);
/// <out>/cells/<id>/checkpoint: the `difftop rl --out` of an RL cell.
std::string RlRunDir(const std::string& out_dir, const std::string& cell_id);

/// The arguments after `rl` of the cell's run (see the file comment); `resume` adds --resume.
std::vector<std::string> RlCellArgs(const std::string& out_dir, const CellSpec& spec, int threads,
                                    bool resume, bool progress);

/// Runs the RL cell and writes its result.json (failures are recorded there and returned, as RunCell's).
CellResult RunRlCell(const std::string& out_dir, const CellSpec& spec, bool progress);

}  // namespace difftop
