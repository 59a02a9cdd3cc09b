#pragma once
/// The benchmark runner: `difftop bench` runs every cell of a suite (apps/suite.h) and writes the
/// results directory; `difftop report <dir>` rebuilds its tables and plots (apps/report.h).
///
///   SuitePlan plan = PlanSuite(LoadSuiteConfig("quick"));     // validated before any work
///   RunnerOptions options;
///   options.out_dir = "results/quick";
///   options.workers = 2;
///   BenchSummary s = RunBench(plan, options);
///
/// Cells. A cell is (task, observation mode, policy entry, training seed); a reference row (noop, expert:
/// apps/reference_policies.h) is one cell per (task, mode) that needs no demonstrations and skips
/// training, and is otherwise evaluated like any cell. Its work: the demonstrations
/// of its (task, mode) (recorded once per suite output, reused by every cell and by later runs), training
/// through the policy registry into <out>/cells/<id>/checkpoint (with the base cell's checkpoint as
/// TrainRequest::base_dir when the entry names a base; with the cell's validation_eval, evaluations on
/// the first validation seeds during training: apps/evaluate.h ValidationEvaluator), evaluation of the LAST checkpoint (reloaded from
/// disk, as `difftop eval` would) on the cell's evaluation seeds (its suite's eval_split; the worker first
/// refuses a spec whose validation range or validation-split seeds reach the demonstration or test seeds), rollout videos of the first `videos`
/// evaluation episodes, and <out>/cells/<id>/result.json, written atomically: status "ok" or "failed"
/// with the error, the episode records, the training summary and the timings. A cell whose training or
/// evaluation throws (a config error in the policy YAML, a diverged loss, a missing file) is recorded as
/// failed with the message; a worker killed by a signal (SIGKILL from the OOM killer, a crash, an abort)
/// is started once more, the reason kept in result.json ("retries"), and when the retry is killed too the
/// cell is recorded as failed with the signal ("signal") and the end of its log; a cell whose base cell failed is recorded as failed ("base <name>
/// failed: ...") without running; a cell whose demonstrations could not be recorded likewise. The suite
/// always goes on. Videos are best effort: they are rendered by evaluating the first episodes again
/// (which must reproduce the same records; a mismatch or a video error is a warning in result.json,
/// never a failure).
///
/// RL cells (a suite with an `rl:` section, apps/suite.h) need no demonstrations and no base: the worker
/// runs `difftop rl` and its final test-seed evaluation (apps/rl_cell.h: RunRlCell, which RunCell calls)
/// and writes the same result.json; everything below holds for them too. With `resume` (and on the retry
/// after a signal) an RL cell's unfinished run directory is kept when its cell.yaml is unchanged
/// (PrepareCellDir) and the run continues from its last checkpoint rather than from scratch.
///
/// Workers. Every job (a demonstration set or a cell) runs in a child process: fork + exec of the
/// difftop executable with the hidden `bench-cell` command, which reads the job's spec from the output
/// directory (<out>/cells/<id>/cell.yaml, <out>/demos/<name>.yaml) and writes the job's files; its stdout
/// and stderr go to <out>/cells/<id>/log.txt (or <out>/demos/<name>.log). At most `workers` jobs run at
/// once. Scheduling takes the first runnable job: demonstration sets first (suite order), then cells
/// whose demonstrations exist and whose base cell has finished, base cells first, then cells built on
/// a base, then the rest (each group in suite order). Workers die with the runner
/// (PR_SET_PDEATHSIG; apps/process_pool.h), so an interrupted run leaves no process behind.
///
/// Determinism. A cell is a pure function of its CellSpec (seeds come from the suite and the task
/// configs, never from scheduling; training and evaluation are single-threaded and seeded), so the
/// results do not depend on `workers`, `threads` or on the order cells finish. The assembled files are written in
/// suite order (task, mode, policy entry, seed) from the per-cell results, and episodes.jsonl and
/// cells.jsonl hold no wall-clock field: 1 and N workers give byte-identical files. Timings go to
/// timing.json and timing.md only.
///
/// Interruption and --resume. Results are per cell and atomic, so killing the runner loses only the
/// cells in flight. Without `resume`, an output directory that already holds cell results is refused
/// (ConfigError) rather than overwritten. With `resume`, a cell whose result.json exists and carries the
/// cell's current fingerprint (apps/suite.h: every input that determines its results) is kept, failed
/// ones included except those that failed by a signal (CellResult::FailedBySignal: an OOM kill is not a
/// result); every other cell is redone from scratch (its directory is cleared first). A kept base
/// cell whose checkpoint is missing (a fresh clone of a committed results directory has no checkpoints
/// or demonstrations) is redone too when a cell to be run builds on it; training is deterministic, so
/// it gives the same result. A cached demonstration file is reused only when it reads back completely
/// with every checksum matching and its cache key (DemosSpec::cache_key: the inputs that made it) is the
/// spec's; otherwise it is recorded again, with a line on stderr. Workers
/// killed by SIGINT, SIGTERM or SIGHUP count as an interruption: the runner stops the others and throws,
/// recording nothing for them.
///
/// Output directory:
///   suite.yaml              the resolved suite
///   episodes.jsonl          every evaluation episode, suite order (apps/report.h: BenchEpisodeToJson)
///   cells.jsonl             one line per planned cell: id, task, obs, policy, kind, seed, status, error
///   timing.json, timing.md  training and evaluation time per cell (timing.json: of train_s, the
///                           evaluations during training as validation_eval_s), ms per action, demos
///                           time, wall time
///   table.md, table.csv     the results table (apps/report.h), stating the success definition and the
///                           checkpoint rule; refreshed after every finished cell (marked partial)
///   success.png             success per task and column with 95% Wilson intervals
///   loss_<task>_<obs>.png   training loss curves (mean over seeds) of every policy entry
///   curves/                 with validation_eval: learning curves per (task, obs, entry) and curves.csv
///                           (apps/curves.h)
///   demos/                  demonstration files (<task>-<obs>-n<count>-<hash>.h5), their specs and logs
///   cells/<task>/<obs>/<policy>/seed<k>/
///       cell.yaml           the resolved cell spec
///       checkpoint/         checkpoint.h5, config.yaml (resolved run and policy config), task.yaml
///                           (resolved task config), train_log.jsonl (with the in-training
///                           evaluations on validation seeds when the cell has validation_eval); under
///                           results/ only the last three are committed (.gitignore)
///       result.json, log.txt, videos/seed_<seed>.mp4
///
/// Progress (stderr): a line per finished cell, "[3/12] lift_cube/state/bc/seed0: success 0.92 [0.81,
/// 0.97] in 41s (elapsed 2m03s, ETA 6m10s)", and one per demonstration set. The ETA assumes the
/// remaining cells take as long as the finished ones (per worker).
///
/// Concurrency: the run holds an exclusive lock on <out>/.lock (core/atomic_file.h: DirectoryLock) while
/// it writes the directory; a second run into it fails at once with a ConfigError naming the holder.
/// Every file is written atomically (core/atomic_file.h).
///
/// Other launchers: apps/cell_job.h runs one cell of a plan as the job of any engine (`difftop bench
/// --cell`), through the same worker and the same files, and apps/slurm_launcher.h submits a suite as
/// Slurm job arrays of those jobs; the functions after DemosSpecPath below are the steps they share.
///
/// Thread-safety: RunBench forks; call it from a single-threaded process.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "apps/evaluate.h"
#include "apps/report.h"
#include "apps/suite.h"
#include "learning/trainer.h"
#include "core/json_io.h"

namespace difftop {

struct RunnerOptions {
  std::string out_dir;
  /// Worker processes (>= 1).
  int workers = 1;
  /// Compute threads of each worker (`bench-cell --threads`; core/parallel.h). Results do not depend on it;
  /// timing.json records it. `difftop bench` divides the CPU cores among the workers.
  int threads = 1;
  bool resume = false;
  /// The difftop executable that runs `bench-cell`; empty: this process's own (/proc/self/exe).
  std::string executable;
  /// Per-cell lines and the ETA on stderr.
  bool progress = true;
  /// Test hook: once this many cells have been recorded in this run, the runner kills itself with
  /// SIGKILL (its workers die with it), simulating an interruption. 0: never.
  int kill_after_cells = 0;
};

struct BenchSummary {
  int cells = 0;
  int ok = 0;
  int failed = 0;
  int reused = 0;  // finished cells kept from an earlier run (--resume)
  double wall_s = 0.0;
};

/// Runs the plan (see the file comment). Throws ConfigError for an unusable output directory or
/// executable, and std::runtime_error when interrupted; cell failures are results, not exceptions.
BenchSummary RunBench(const SuitePlan& plan, const RunnerOptions& options);

/// What a cell produced (result.json).
struct CellResult {
  std::string id;
  std::string fingerprint;
  std::string task, obs, policy, policy_kind;
  uint64_t train_seed = 0;
  std::string base;
  CellState status = CellState::kFailed;  // kOk or kFailed
  std::string error;                      // why it failed (empty when ok)
  std::vector<std::string> warnings;
  /// Why earlier attempts of the cell were retried ("worker killed by signal 9 (Killed) after 12s; ...").
  std::vector<std::string> retries;
  /// The signal that killed the cell's worker (its last attempt), 0 when none did.
  int signal = 0;
  std::vector<EpisodeRecord> episodes;
  TrainSummary train;  // NaN / 0 when training did not finish
  double train_s = 0.0, eval_s = 0.0, video_s = 0.0, total_s = 0.0;
  bool ok() const { return status == CellState::kOk; }
  /// Failed because a worker was killed by a signal: its own, its base cell's or its demonstrations'
  /// (--resume runs it again). Also recognizes the records of older versions, which kept the signal in
  /// the error only.
  bool FailedBySignal() const {
    return status == CellState::kFailed &&
           (signal != 0 || error.find("worker killed by signal") != std::string::npos);
  }
};

Json CellResultToJson(const CellResult& result);
/// nlohmann::json::exception naming a missing key or a wrong type; std::invalid_argument for a status
/// other than "ok" or "failed".
CellResult CellResultFromJson(const Json& json);

/// <out>/cells/<id>
std::string CellDir(const std::string& out_dir, const std::string& cell_id);

/// Worker entry points (`difftop bench-cell`). RunCell trains and evaluates the cell and writes its
/// result.json; failures of the cell are recorded there and returned, not thrown. RunDemosJob records
/// the demonstrations into <out>/<spec.file> (through a temporary file and a rename); it throws on
/// failure.
CellResult RunCell(const std::string& out_dir, const CellSpec& spec, bool progress = true);
void RunDemosJob(const std::string& out_dir, const DemosSpec& spec, bool progress = true);

/// <out>/<spec.file> with ".h5" replaced by ".yaml": where the runner writes a demos job's spec.
std::string DemosSpecPath(const std::string& out_dir, const DemosSpec& spec);

// ---- For launchers other than the local workers (apps/cell_job.h, apps/slurm_launcher.h): the same
// steps, exposed.

/// <out>/<spec.file> with ".h5" replaced by ".time.json": the recording time of a demonstration set.
std::string DemosTimingPath(const std::string& out_dir, const DemosSpec& spec);
/// Whether the cached demonstration file of `spec` in `out_dir` can be reused: it exists, verifies
/// completely and carries the spec's cache key. When it exists but cannot be reused, it is removed and
/// `*why` says why (empty when the file is simply missing or reusable).
bool DemosFileUsable(const std::string& out_dir, const DemosSpec& spec, std::string* why);
/// Whether the checkpoint at `path` exists and opens (format and version).
bool CheckpointOpens(const std::string& path);
/// The result of a cell that could not run (its base or its demonstrations failed): its labels, status
/// failed with `error`. RecordUnrunCell writes it into a fresh cell directory (cell.yaml, result.json).
CellResult UnrunCellResult(const CellSpec& spec, const std::string& error);
void RecordUnrunCell(const std::string& out_dir, const CellSpec& spec, const CellResult& result);
/// Before a cell runs: clears <out>/cells/<id> and writes its cell.yaml; except, when
/// `keep_unfinished_rl_run`, for an RL cell whose directory holds a run checkpoint under the same
/// cell.yaml (the same spec, so the same fingerprint): then only a stale result.json is removed and true
/// is returned, and the worker resumes the run (apps/rl_cell.h). RunBench keeps such runs with --resume and
/// on the retry after a signal; a cell job (apps/cell_job.h) always.
bool PrepareCellDir(const std::string& out_dir, const CellSpec& spec, bool keep_unfinished_rl_run);
/// Writes <out>/result.json of a cell atomically.
void WriteCellResult(const std::string& path, const CellResult& result);
/// The files assembled from the per-cell results (nullopt: no result yet), as RunBench writes them:
/// episodes.jsonl, cells.jsonl, timing.json, then the report (apps/report.h).
void WriteBenchOutputs(const SuitePlan& plan, const std::string& out_dir,
                       const std::vector<std::optional<CellResult>>& results, const std::vector<double>& demos_seconds,
                       int workers, int threads, double wall_s);
/// The text RunBench writes into <out>/suite.yaml.
std::string ResolvedSuiteText(const SuitePlan& plan);

}  // namespace difftop
