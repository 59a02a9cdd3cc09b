#pragma once
/// `difftop bench --launcher slurm`: a suite as Slurm job arrays, one array task per cell, each running
/// `difftop bench --suite <out>/suite.yaml --out <out> --cell <id>` (apps/cell_job.h: the same steps and
/// files as a local worker, so the results are byte-identical to a local run's).
///
///   SlurmOptions options;
///   options.partition = "cpu";
///   options.array_parallelism = 64;
///   const SlurmSubmission s = SubmitToSlurm(PlanSuite(LoadSuiteConfig("full")), "/nfs/out/full",
///   options);
///
/// What is submitted (the scripts stay in <out>/slurm/ and can be resubmitted by hand):
///   s<n>-demos.sh     an array over the demonstration sets that the cells to run need and that are not
///                     cached (`--demos <task>/<obs>`), when there are any;
///   s<n>-level<k>.sh  an array over the cells to run of dependency level k (apps/cell_job.h: CellLevels;
///                     level 0 has no base), each waiting for the array before it (--dependency=afterany:
///                     the base cells' arrays and the demonstrations; a cell whose base failed is recorded
///                     failed as locally, never left pending);
///   s<n>-*.txt        the array's items, line k+1 for task k;
///   logs/             the tasks' Slurm output (<array>_<job>_<task>.out; the cell's own log is
///                     cells/<id>/log.txt);
///   jobs.jsonl        one line per submitted array: submission, job id, array name, kind, list, tasks.
/// n counts the submissions into <out> (1, then 2 for the first --resume, ...).
///
/// Which cells: without `resume`, every cell, and an <out> that holds results is refused as locally; with
/// `resume`, only those apps/cell_job.h: CellsToRun selects (missing, stale, failed by a signal, a base
/// whose checkpoint is gone). A submission is refused while jobs of an earlier one are still queued (a
/// second array of the same cells would race them) or while cell jobs run (<out>/.lock).
///
/// <out> and the difftop executable must be on a filesystem every node mounts at the same path; the
/// scripts name both by absolute path.

#include <string>
#include <vector>

#include "apps/cell_job.h"
#include "apps/suite.h"

namespace difftop {

struct SlurmOptions {
  /// sbatch --partition / --time / --mem; empty: not passed (the cluster's defaults).
  std::string partition, time, mem;
  /// sbatch --cpus-per-task, and the cell's compute threads (`--threads`).
  int cpus_per_task = 1;
  /// The "%K" of --array: at most K tasks of each array run at once; 0: no limit.
  int array_parallelism = 0;
  /// More sbatch arguments, passed to every sbatch before the script (e.g. --account=robots).
  std::vector<std::string> sbatch_args;
  bool resume = false;
  /// The difftop executable the tasks run; empty: this process's own.
  std::string executable;
  /// The sbatch and squeue programs (looked up on PATH when not absolute).
  std::string sbatch = "sbatch";
  std::string squeue = "squeue";
  bool progress = true;
};

struct SlurmSubmission {
  int cells = 0;                     // planned
  int to_run = 0;                    // submitted
  int demos = 0;                     // demonstration sets submitted
  std::vector<std::string> job_ids;  // in submission order
};

/// Plans and submits (see the file comment). ConfigError for unusable options or output directory, or
/// when sbatch fails (its output quoted); the jobs submitted before a failing sbatch stay queued and are
/// named in the message.
SlurmSubmission SubmitToSlurm(const SuitePlan& plan, const std::string& out_dir, const SlurmOptions& options);

/// What Slurm's queue says of each cell of the plan (plan order), from <out>/slurm/jobs.jsonl and
/// `squeue`: running or pending tasks with their job, and cells whose task left the queue without a
/// result (with the task's Slurm log). Empty when <out> has no submission; `*note` says why the queue
/// could not be read (squeue missing or failing), and the cells then show only what <out> holds.
std::vector<EngineCellInfo> SlurmCellInfo(const SuitePlan& plan, const std::string& out_dir,
                                          const std::string& squeue, std::string* note);

}  // namespace difftop
