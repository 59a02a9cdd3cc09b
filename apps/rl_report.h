#pragma once
/// The report of an RL suite (apps/suite.h: a suite with an `rl:` section), rebuilt from its results
/// directory by `difftop report` (apps/report.h: WriteReport calls WriteRlReport for an RL suite).
///
///   WriteRlReport("results/rl", LoadSuiteConfig("results/rl/suite.yaml"));
///
/// Inputs: suite.yaml, cells.jsonl, episodes.jsonl (the final evaluations on test seeds, one line per
/// episode, its return as metric "return": apps/rl_cell.h) and every cell's
/// cells/<task>/<obs>/<agent>/seed<k>/checkpoint/train_log.jsonl (rl/online_loop.h: one line per
/// episode; the lines with "eval_return" are the loop's evaluations on the task's validation seeds).
///
/// Statistics: every number is a mean over training seeds with the 95% Student-t interval over seeds
/// (MeanAndTInterval of apps/report.h; n = 1: no interval). Per seed:
///   - return / success at S environment steps (the suite's rl.report_steps): the seed's first
///     validation evaluation at env_step >= S (the loop evaluates at the episode end that passes a multiple
///     of loop.eval_every, so at S itself for episodes that divide it); a seed whose log has not reached S
///     has none;
///   - final return / success (test): the mean over the cell's final-evaluation episodes (test seeds);
///   - act_ms and update_ms: the mean over the log's lines that have them (each line: the mean per planned
///     action, resp. per update, of that episode); per row and per agent, the mean over cells.
///   Success is the suite's definition (success_once or success_at_end), the validation evaluations'
///   "eval_success_once" / "eval_success".
///   Paired differences (table.md): every agent of a (task, obs) after the first minus the first (the
///   suite's first policy entry: the baseline), per training seed over the seeds both have (the same
///   seed index, so the same validation and test seeds), mean with its t-interval.
///   table.md and the curve plots clip a success interval to [0, 1], as the imitation tables do;
///   table.csv and curves/rl_curves.csv keep its ends.
/// Learning curves: the k-th validation evaluation of every seed of an (task, obs, agent) is one point:
/// x the mean over seeds of its env_step (or of its wall_s, the loop's wall time), y the mean of return
/// (success) with its t-interval; a point exists where at least one seed has k evaluations.
///
/// Outputs: table.md (return and success at the report steps and final, compute, failed cells, the rule
/// line saying which numbers are on validation and which on test seeds), table.csv (one row per
/// (task, obs, agent): "<what> mean", "<what> t_lo", "<what> t_hi", "<what> seeds" for every
/// "val_return@<S>", "val_success@<S>" (validation seeds), "test_return", "test_success", then "act_ms", "update_ms"), curves/
/// rl_curves.csv (task, obs, agent, eval_index, seeds, env_step, wall_s, return_mean, return_t_lo,
/// return_t_hi, success_mean, success_t_lo, success_t_hi) and curves/rl_<task>_<obs>.png (return and
/// success against environment steps and against wall time, one mean line per agent and its interval's
/// two ends as lines of their own).

#include <cstdint>
#include <string>
#include <vector>

#include "apps/report.h"
#include "apps/suite.h"

namespace difftop {

/// One validation evaluation of a run (a train_log.jsonl line with "eval_return").
struct RlEvalPoint {
  int64_t env_step = 0;
  double wall_s = 0.0;
  double ret = 0.0, success_at_end = 0.0, success_once = 0.0;
};

/// A cell's log, read.
struct RlCellLog {
  std::string task, obs, agent;
  uint64_t seed = 0;
  std::vector<RlEvalPoint> evals;        // in log order
  double act_ms = 0.0, update_ms = 0.0;  // means over the lines with them (NaN: none)
  int64_t env_steps = 0;
  double wall_s = 0.0;
};
/// DataError located at the line for a line that is not JSON or lacks env_step / wall_s.
RlCellLog ReadRlCellLog(const std::string& path);

/// One row of the table: (task, obs, agent).
struct RlRow {
  std::string task, obs, agent;
  int cells = 0, failed = 0, pending = 0;
  std::vector<SeedStats> return_at, success_at;  // per report step
  SeedStats test_return, test_success;
  SeedStats act_ms, update_ms;  // over cells
};
/// A paired difference: agent a minus agent b (the first agent of the same task and observation mode),
/// per training seed over the seeds both have, at every report step and on the test seeds.
struct RlPaired {
  std::string task, obs, a, b;
  std::vector<SeedStats> return_at, success_at;  // per report step
  SeedStats test_return, test_success;
};
struct RlTable {
  std::vector<int64_t> report_steps;
  SuccessMetric success = SuccessMetric::kSuccessOnce;
  std::vector<RlRow> rows;  // in cell (suite) order
  std::vector<RlPaired> paired;  // every row after the first of its (task, obs), minus that first
  std::vector<CellStatus> failures;
  int test_episodes = 0;  // per cell (the most any cell has)
};
/// `cells`: cells.jsonl; `logs`: the logs of those that have one; `episodes`: episodes.jsonl.
RlTable BuildRlTable(const std::vector<CellStatus>& cells, const std::vector<RlCellLog>& logs,
                     const std::vector<BenchEpisode>& episodes, const std::vector<int64_t>& report_steps,
                     SuccessMetric success);

std::string FormatRlTableMarkdown(const RlTable& table, const SuiteConfig& suite);
std::string FormatRlTableCsv(const RlTable& table);

/// One point of a learning curve (see the file comment).
struct RlCurvePoint {
  int index = 0;
  double env_step = 0.0, wall_s = 0.0;
  SeedStats ret, success;
};
struct RlCurve {
  std::string task, obs, agent;
  std::vector<RlCurvePoint> points;
};
std::vector<RlCurve> BuildRlCurves(const std::vector<RlCellLog>& logs, SuccessMetric success);
std::string FormatRlCurvesCsv(const std::vector<RlCurve>& curves);

/// Writes table.md, table.csv and curves/ of an RL suite's directory (see the file comment).
void WriteRlReport(const std::string& dir, const SuiteConfig& suite);

}  // namespace difftop
