#pragma once
/// Learning curves of a suite's results directory (docs/protocol.md rules 2 and 3), rebuilt from the
/// cells' train_log.jsonl files by `difftop report` (apps/report.h: WriteReport calls these).
///
///   const std::vector<CellCurve> curves = ReadCurves("results/quick", cells);   // cells.jsonl's lines
///   WriteFileAtomic("results/quick/curves/curves.csv", FormatCurvesCsv(curves));
///   WriteCurvePlots("results/quick/curves", curves, SuccessMetric::kSuccessOnce);
///
/// A cell's log is <dir>/cells/<task>/<obs>/<policy>/seed<k>/checkpoint/train_log.jsonl (committed with the
/// suite: .gitignore keeps train_log.jsonl, config.yaml and task.yaml of results/**/checkpoint/). Its
/// in-training evaluation lines (learning/trainer.h: {"step", "validation_eval": {...}, "train_s",
/// "wall_s", "eval_s"}) are the curve's points; its "train_loss" lines the loss curve.
///
/// Plots: one PNG per (task, obs, policy) entry, curves/<task>_<obs>_<policy>.png, one line per training
/// seed in every panel: validation success (the suite's definition) and the mean of each task metric at
/// the end of the episode, each against the training step (left) and against the training time
/// excluding the evaluations (right), then the training loss against the step. Entries without any
/// evaluation line get no PNG.
///
/// curves.csv: one row per evaluation, cells in suite order, then step: task, obs, policy, train_seed,
/// step, train_s, wall_s, episodes, success_once, success_at_end, then one column per task metric (the
/// union over tasks, sorted; empty where the task has no such metric). Everything but train_s and wall_s
/// is a pure function of the suite and its seeds.

#include <cstdint>
#include <map>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "apps/evaluate.h"
#include "apps/report.h"
#include "learning/trainer.h"

namespace difftop {

/// One in-training evaluation of a cell.
struct CurvePoint {
  int64_t step = 0;
  double train_s = 0.0;  // training time before it, excluding the evaluations
  double wall_s = 0.0;   // time since training started, the earlier evaluations included
  InTrainingEval eval;
};

/// The curves of one cell (a trained (task, obs, policy entry, training seed)).
struct CellCurve {
  std::string task, obs, policy;
  uint64_t train_seed = 0;
  std::vector<CurvePoint> points;                   // in step order
  std::vector<std::pair<int64_t, double>> loss;     // (step, train_loss)
};

/// The curves in the train_log.jsonl at `path` (labels left empty). DataError located at the line for a
/// malformed evaluation line or a file that is not JSON Lines.
CellCurve ReadCellCurve(const std::string& path);

/// Every listed cell with a train_log.jsonl in `dir` (reference rows and cells without a log skipped),
/// in the order of `cells`.
std::vector<CellCurve> ReadCurves(const std::string& dir, const std::vector<CellStatus>& cells);

/// The checkpoint-rule column of the report (docs/protocol.md rule 3): for each training seed the mean of
/// its last `last` in-training evaluations (all of them when it has fewer) under `success`, and the
/// mean over seeds with its 95% t-interval (MeanAndTInterval).
using EntryKey = std::tuple<std::string, std::string, std::string>;  // (task, obs, policy entry)
std::map<EntryKey, ValidationColumn> ValidationLastMeans(const std::vector<CellCurve>& curves, int last,
                                                         SuccessMetric success);

std::string FormatCurvesCsv(const std::vector<CellCurve>& curves);
/// Writes the PNGs described in the file comment into `dir` (which must exist).
void WriteCurvePlots(const std::string& dir, const std::vector<CellCurve>& curves, SuccessMetric success);

}  // namespace difftop
