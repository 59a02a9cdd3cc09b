#pragma once
/// Benchmark reports: the tables and plots of a suite's results directory (apps/runner.h), rebuilt from
/// its files alone by `difftop report <dir>`.
///
///   WriteReport("results/quick");   // table.md, table.csv, timing.md, success.png, loss_*.png
///
/// Inputs in <dir>: episodes.jsonl (required), and when present: cells.jsonl (failed and unfinished
/// cells), suite.yaml (name, description, success definition, checkpoint rule,
/// eval split, comparisons), timing.json (timing.md),
/// cells/<task>/<obs>/<policy>/seed<k>/checkpoint/train_log.jsonl (loss curves; with in-training
/// evaluations, the learning curves in curves/ and the validation column: apps/curves.h).
///
/// The tables (docs/protocol.md). Rows are tasks, columns "<policy> (<obs>)", both in order of first
/// appearance in episodes.jsonl / cells.jsonl (suite order), columns grouped by observation mode. The
/// headline entry is the mean over training seeds of each seed's success rate with a 95% Student-t
/// interval over seeds ("0.75 [0.13, 1.00] (3 seeds x 50)", clipped to [0, 1]; one seed: no interval,
/// said; a reference row: "reference, 1 run"), under the suite's success definition (success_once: the
/// success condition held at some step; or success_at_end), then the same table under the other
/// definition. A secondary table pools every episode of every training seed: the rate with the 95%
/// Wilson interval over the pooled episodes (core/stats.h). Then the task metrics (mean over episodes of
/// each metric at the end of the episode, and of its maximum over the episode, e.g. push_t coverage),
/// and "Paired differences" for the suite's comparisons (PairedDifferences). Cells that failed
/// contribute no episodes; the entry says how many seeds failed ("2/3 seeds failed") or "failed", and a
/// list under the tables gives each error. The checkpoint rule (default: last) and the success
/// definition are stated above the tables, and the rule again in one line above each table. When the cells
/// evaluated during training (suite key validation_eval), each headline column is followed by its
/// validation column: the mean over training seeds of each seed's mean success over its last
/// `validation_mean_last` in-training evaluations on validation seeds ("0.80 [0.55, 1.00] (3 seeds)"),
/// reported beside the headline, never used to select anything.
///
/// table.csv: one row per task; per column the fields "<col> success", "<col> ci_lo", "<col> ci_hi"
/// (pooled, Wilson), "<col> episodes", "<col> failed_seeds", "<col> seed_mean", "<col> seed_t_lo",
/// "<col> seed_t_hi" (the headline, interval not clipped), "<col> seeds", the same three for the other
/// success definition ("<col> success_at_end seed_mean", ...), then "<col> <metric>" (mean at the end) and
/// "<col> max_<metric>" (mean of the maximum) for every metric; numbers in shortest round-trip form,
/// empty where there is no data; with a validation column also "<col> val_last_mean", "<col> val_last_t_lo",
/// "<col> val_last_t_hi", "<col> val_last_seeds" after "<col> seeds".

#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "apps/evaluate.h"
#include "apps/suite.h"
#include "core/json_io.h"
#include "core/stats.h"
#include "core/yaml_io.h"

namespace difftop {

/// One line of a suite's episodes.jsonl: an evaluation episode with the suite's labels.
struct BenchEpisode {
  std::string policy;       // the suite's policy entry (column label)
  std::string policy_kind;  // its registry kind (record.policy holds the same)
  uint64_t train_seed = 0;
  EpisodeRecord record;  // record.ms_per_action is not stored (wall-clock): 0 when read back
};

/// {"task", "obs", "policy" (the entry), "policy_kind", "train_seed", "seed", "success_once",
///  "success_at_end", <metric>, "max_<metric>", "steps", "numerical_failures", "failure"}: EpisodeToJson's
/// fields without "ms_per_action", in that order.
Json BenchEpisodeToJson(const BenchEpisode& episode);
/// nlohmann::json::exception naming a missing key or a wrong type.
BenchEpisode BenchEpisodeFromJson(const Json& json);
/// DataError located at the line for a malformed file.
std::vector<BenchEpisode> ReadBenchEpisodes(const std::string& path);

/// Where a cell stands: finished ("ok"), failed ("failed") or not finished yet ("pending"), as written in
/// cells.jsonl, result.json and timing.json.
enum class CellState { kOk, kFailed, kPending };
DIFFTOP_ENUM_NAMES(CellState, {CellState::kOk, "ok"}, {CellState::kFailed, "failed"},
                   {CellState::kPending, "pending"})

/// One line of cells.jsonl.
struct CellStatus {
  std::string cell, task, obs, policy, policy_kind;
  uint64_t train_seed = 0;
  CellState status = CellState::kPending;
  std::string error;
};
Json CellStatusToJson(const CellStatus& status);
/// nlohmann::json::exception or std::invalid_argument (an unknown status) for a malformed line.
CellStatus CellStatusFromJson(const Json& json);
/// DataError located at the line for a malformed file.
std::vector<CellStatus> ReadCellStatuses(const std::string& path);

/// Mean, sample standard deviation and 95% Student-t interval of the mean of `x` (the values of
/// independent training seeds): mean +- t_{0.975, n-1} * sd / sqrt(n), t from Boost.Math's students_t.
/// Not clipped. n = 0: all NaN; n = 1: the mean, NaN elsewhere (no interval from one seed).
struct SeedStats {
  int n = 0;
  double mean = 0.0, sd = 0.0;
  Interval ci;
};
SeedStats MeanAndTInterval(const std::vector<double>& x);

/// The checkpoint-rule column of an entry (docs/protocol.md rule 3; apps/curves.h: ValidationLastMeans):
/// for each training seed the mean success of its last few in-training evaluations on validation seeds,
/// and the mean over seeds with its 95% t-interval.
struct ValidationColumn {
  std::vector<uint64_t> seeds;
  std::vector<double> seed_means;  // parallel to seeds
  SeedStats stats;
};

/// One (task, column) entry of the table.
struct TableEntry {
  int episodes = 0;
  int successes = 0;
  Interval ci;                     // 95% Wilson over the pooled episodes
  std::vector<double> seed_rates;  // success rate of each training seed with episodes, in seed order
  std::vector<uint64_t> seeds;     // those training seeds (parallel to seed_rates)
  /// The evaluation (test) seeds of each training seed's episodes, in episode order (pairing checks them).
  std::map<uint64_t, std::vector<uint64_t>> eval_seeds;
  double seed_mean = 0.0;          // mean of seed_rates (NaN without any): the headline
  double seed_std = 0.0;           // sample standard deviation of seed_rates (NaN with fewer than 2)
  Interval seed_ci;                // 95% Student-t interval of the mean over seeds (NaN with fewer than 2)
  std::map<std::string, double> mean_metrics, mean_max_metrics;
  int cells = 0;  // cells known for the entry (from cells.jsonl, else from the episodes)
  int failed_cells = 0;
  int pending_cells = 0;
  double rate() const { return episodes ? static_cast<double>(successes) / episodes : 0.0; }
};

struct ResultsTable {
  SuccessMetric success = SuccessMetric::kSuccessOnce;                      // the definition used
  std::vector<std::string> tasks;                                           // rows
  std::vector<std::pair<std::string, std::string>> columns;                 // (policy entry, obs)
  std::map<std::pair<std::string, std::string>, std::string> column_kinds;  // column -> policy kind
  /// entries[{task, column index}]; absent where the task has no such column.
  std::map<std::pair<std::string, int>, TableEntry> entries;
  std::map<std::string, std::vector<std::string>> task_metrics;  // metric names per task, sorted
  std::vector<CellStatus> failures;                              // failed cells, in order
  int planned_cells = 0;                                         // from cells.jsonl (0 when absent)
  int pending_cells = 0;
  /// The validation column beside the headline, by (task, column index) (empty: no in-training
  /// evaluations), and how many last evaluations of each seed it averages.
  std::map<std::pair<std::string, int>, ValidationColumn> validation;
  int validation_last = 0;
  EvalSplit eval_split = EvalSplit::kTest;  // the seeds the entries were evaluated on (the suite's split)
};


/// One paired comparison (SuiteConfig::comparisons) on one task, or averaged over the tasks (task ""):
/// for every training seed k that both entries have, on the same evaluation seeds, d_k = rate_a(k) -
/// rate_b(k) (for the average over tasks: d_k = the mean over the tasks of their d_k, counting only seeds
/// present on every task of the comparison). A reference row (noop, expert: one untrained run) is paired
/// with every seed of the other entry. `stats` are over the d_k.
struct PairedDifference {
  std::string a, b, obs;
  std::string task;  // "" for the average over tasks
  std::vector<std::string> tasks;  // the tasks averaged (task == "")
  std::vector<uint64_t> seeds;
  std::vector<double> diffs;
  SeedStats stats;
  std::string note;  // why seeds were left out (different evaluation seeds, missing seeds); "" when none
};
/// Every comparison, per observation mode where both entries have a column, per task in row order, then
/// the average over those tasks (when there are at least two; tasks of another observation mode are
/// averaged separately). Entries missing from the table are skipped.
std::vector<PairedDifference> PairedDifferences(const ResultsTable& table, const std::vector<SuiteComparison>& comparisons);

/// Aggregates episodes (and cell statuses, possibly empty) as described in the file comment, counting
/// an episode as a success under `success`.
ResultsTable BuildResultsTable(const std::vector<BenchEpisode>& episodes,
                               const std::vector<CellStatus>& cells, SuccessMetric success);

/// What the table's header states.
struct ReportHeader {
  std::string suite;  // name
  std::string description;
  CheckpointRule checkpoint = CheckpointRule::kLast;
  EvalSplit eval_split = EvalSplit::kTest;
  std::vector<SuiteComparison> comparisons;
  int validation_mean_last = 3;
};

/// "<col> (<obs>)"
std::string ColumnLabel(const std::pair<std::string, std::string>& column);
/// "0.92 [0.85, 0.96]" (two decimals).
std::string FormatRate(const TableEntry& entry);
/// `other`: the same episodes under the other success definition (its table follows the headline's);
/// nullptr: none.
std::string FormatTableMarkdown(const ResultsTable& table, const ReportHeader& header,
                                const ResultsTable* other = nullptr);
/// `other` as for FormatTableMarkdown: its per-seed means and intervals are added as "<col> <definition> ..."
/// fields.
std::string FormatTableCsv(const ResultsTable& table, const ResultsTable* other = nullptr);

/// Rebuilds every report file of `dir` from its inputs (see the file comment). DataError when
/// episodes.jsonl is missing or malformed.
void WriteReport(const std::string& dir);

}  // namespace difftop
