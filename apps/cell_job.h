#pragma once
/// One cell of a suite as a job of any engine (Slurm, GNU parallel, HTCondor, a Kubernetes Job):
/// `difftop bench --suite S --out DIR --cell <id>` and `--list-cells`, and the state of a results
/// directory (`difftop bench --out DIR --status`). apps/slurm_launcher.h submits these jobs to Slurm.
///
///   const SuitePlan plan = PlanSuite(LoadSuiteConfig("quick"));
///   for (const std::string& id : ListCells(plan, 0)) ...      // the cells that need no base
///   CellJobOptions options;
///   options.out_dir = "out/quick";
///   const CellResult r = RunCellJob(plan, "lift_cube/state/bc/seed0", options);
///
/// A cell job does what a local worker of `difftop bench` does for that cell (apps/runner.h), in the
/// same files, so the results do not depend on the launcher:
///   1. <out>/suite.yaml is written (or checked: a directory of another suite, or of other --set values,
///      is refused);
///   2. a cell that is finished (its result.json carries the current fingerprint and it did not fail by
///      a signal) and is not needed again as a base (CellsToRun) is kept: the job prints it and ends;
///   3. its demonstrations are recorded when missing or unusable (`bench-cell --demos` in a child, under
///      an exclusive lock on <out>/demos/<file>.lock, so concurrent cells of one (task, mode) record
///      them once and the others wait and reuse them); when they cannot be recorded, the cell is recorded
///      failed ("demonstrations <id> failed: ...");
///   4. its base cell must be finished: a failed base makes the cell failed ("base <name> failed:
///      ..."), as locally; a base without a result (or whose checkpoint is missing) is an error of the
///      engine's ordering: std::runtime_error, nothing recorded (run the base first: --list-cells
///      --level k lists level k, whose bases are all in levels < k);
///   5. the cell runs in a child `difftop bench-cell` (log in <out>/cells/<id>/log.txt), retried once when
///      killed by a signal other than SIGINT / SIGTERM / SIGHUP, which instead interrupt the job
///      (std::runtime_error, nothing recorded, so a resumed run does it again);
///   6. the assembled files (episodes.jsonl, cells.jsonl, timing.json, the tables) are rewritten from
///      every result in <out> under an exclusive lock on <out>/.collect.lock, so whichever job finishes
///      last leaves them complete (partial ones are marked so by the report).
///
/// Locks (flock; on a shared filesystem it needs flock support, as NFSv4 and Lustre have): a cell job
/// holds <out>/.lock shared (a local `difftop bench` or a submission, which hold it exclusively, cannot
/// start while jobs run, and a job waits up to a minute for them), and <out>/.locks/<id>.lock
/// exclusively (a second job of the same cell fails at once; `--status` reports a held one as running).
///
/// Thread-safety: RunCellJob forks; call it from a single-threaded process.

#include <optional>
#include <string>
#include <vector>

#include "apps/runner.h"
#include "apps/suite.h"

namespace difftop {

struct CellJobOptions {
  std::string out_dir;
  /// Compute threads of the cell's worker (`bench-cell --threads`).
  int threads = 1;
  /// The difftop executable that runs `bench-cell`; empty: this process's own.
  std::string executable;
  bool progress = true;
};

/// The dependency level of every cell (plan order): 0 for a cell without a base, else its base's + 1.
std::vector<int> CellLevels(const SuitePlan& plan);
/// Cell ids by level, then suite order; `level` >= 0 keeps that level only.
std::vector<std::string> ListCells(const SuitePlan& plan, int level = -1);

/// Every finished cell's result in <out> (plan order): result.json with the cell's id and current
/// fingerprint; nullopt for the others (missing, unreadable, stale).
std::vector<std::optional<CellResult>> ReadFinishedResults(const SuitePlan& plan, const std::string& out_dir);
/// Whether each cell must run (plan order), the rule of `--resume`: a cell without a finished result,
/// or with one that failed by a signal; and, transitively, a finished base cell whose checkpoint does not
/// open when a cell to run builds on it (training is deterministic: it gives the same result).
std::vector<bool> CellsToRun(const SuitePlan& plan, const std::string& out_dir,
                             const std::vector<std::optional<CellResult>>& results);

/// Writes <out>/suite.yaml, or checks that the existing one is this plan's (ConfigError located at the
/// file otherwise).
void WriteOrCheckSuiteFile(const SuitePlan& plan, const std::string& out_dir);

/// Records demonstration set `d` of the plan unless its file is usable (see the file comment, step 3).
/// Returns "" on success, else why it failed.
std::string EnsureDemos(const SuitePlan& plan, std::size_t d, const CellJobOptions& options);

/// Runs cell `cell_id` (see the file comment) and returns its result. ConfigError for an unknown cell
/// (naming --list-cells), an unusable directory or a second job of the cell; std::runtime_error when the
/// base has not finished or the worker was interrupted.
CellResult RunCellJob(const SuitePlan& plan, const std::string& cell_id, const CellJobOptions& options);

/// Rewrites the assembled files of <out> from every finished result (step 6). `threads`: recorded in
/// timing.json.
void CollectOutputs(const SuitePlan& plan, const std::string& out_dir, int threads, double wall_s);

/// The state of one cell in a results directory (`--status`).
enum class CellJobState { kDone, kFailed, kRunning, kPending, kMissing };
DIFFTOP_ENUM_NAMES(CellJobState, {CellJobState::kDone, "done"}, {CellJobState::kFailed, "failed"},
                   {CellJobState::kRunning, "running"}, {CellJobState::kPending, "pending"},
                   {CellJobState::kMissing, "missing"})

struct CellStatusLine {
  std::string id;
  CellJobState state = CellJobState::kMissing;
  std::string detail;  // the error of a failed cell; the engine's job of a queued one; why one is missing
  std::string log;     // the log to read (the cell's log.txt, or the engine's output), "" when none
};

/// What an engine's queue knows of a cell (apps/slurm_launcher.h: SlurmCellInfo): queued "running" or
/// "pending" (empty: not queued), a detail (the job, why it waits) and the job's log.
struct EngineCellInfo {
  std::string queued;
  std::string detail;
  std::string log;
};

/// Every cell's state, from <out> (results, the cells' locks) and, when `engine` is given (one entry per
/// cell, plan order), the engine's queue: done (ok), failed (a failed result; its error and log), running
/// (its lock is held, or the engine runs it), pending (queued), missing (none of these; with the engine's
/// detail and log when its job ended without a result).
std::vector<CellStatusLine> CellStates(const SuitePlan& plan, const std::string& out_dir,
                                       const std::vector<EngineCellInfo>& engine = {});
/// The text of `--status`: one summary line, then one line per cell that is not done (failed ones with
/// the last lines of their log).
std::string FormatStatus(const SuitePlan& plan, const std::string& out_dir,
                         const std::vector<CellStatusLine>& states);

}  // namespace difftop
