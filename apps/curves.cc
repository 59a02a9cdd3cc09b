#include "apps/curves.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <set>

#include "apps/reference_policies.h"
#include "core/errors.h"
#include "core/format.h"
#include "core/json_io.h"
#include "core/paths.h"
#include "perception/plot.h"

namespace difftop {
namespace {

std::string CsvNumber(double x) { return std::isfinite(x) ? FormatShortest(x) : ""; }

// The evaluation of one "validation_eval" object of a log line.
InTrainingEval EvalFromJson(const Json& v) {
  InTrainingEval e;
  e.episodes = v.at("episodes").get<int>();
  e.success_once = NumberOrNaN(v.at("success_once"));
  e.success_at_end = NumberOrNaN(v.at("success_at_end"));
  for (auto it = v.at("metrics").begin(); it != v.at("metrics").end(); ++it) e.metrics[it.key()] = NumberOrNaN(it.value());
  return e;
}

double SuccessOf(const InTrainingEval& e, SuccessMetric success) {
  return success == SuccessMetric::kSuccessOnce ? e.success_once : e.success_at_end;
}

// The task metrics of the curves, sorted.
std::vector<std::string> MetricNames(const std::vector<const CellCurve*>& curves) {
  std::set<std::string> names;
  for (const CellCurve* c : curves) {
    for (const CurvePoint& p : c->points) {
      for (const auto& [name, value] : p.eval.metrics) names.insert(name);
    }
  }
  return {names.begin(), names.end()};
}

// One panel: the value `y` of every seed's points against the step or the training time.
RgbImage Panel(const std::vector<const CellCurve*>& seeds, const std::string& title, const std::string& y_label,
               bool against_time, const std::function<double(const InTrainingEval&)>& y, int width, int height,
               std::vector<double> y_include = {}) {
  LinePlot plot;
  plot.y_include = std::move(y_include);
  plot.title = title;
  plot.x_label = against_time ? "training time (s, evaluations excluded)" : "training step";
  plot.y_label = y_label;
  for (const CellCurve* c : seeds) {
    LineSeries s;
    s.label = "seed " + std::to_string(c->train_seed);
    for (const CurvePoint& p : c->points) {
      s.x.push_back(against_time ? p.train_s : static_cast<double>(p.step));
      s.y.push_back(y(p.eval));
    }
    plot.series.push_back(std::move(s));
  }
  return RenderLinePlot(plot, width, height);
}

// The training loss of every seed against the step.
RgbImage LossPanel(const std::vector<const CellCurve*>& seeds, const std::string& title, int width, int height) {
  LinePlot plot;
  plot.title = title;
  plot.x_label = "training step";
  bool positive = true;
  for (const CellCurve* c : seeds) {
    LineSeries s;
    s.label = "seed " + std::to_string(c->train_seed);
    for (const auto& [step, loss] : c->loss) {
      s.x.push_back(static_cast<double>(step));
      s.y.push_back(loss);
      positive = positive && loss > 0.0;
    }
    plot.series.push_back(std::move(s));
  }
  plot.log_y = positive;
  plot.y_label = positive ? "train loss (log scale)" : "train loss";
  return RenderLinePlot(plot, width, height);
}

// The curves grouped by entry (task, obs, policy), in order of first appearance.
std::vector<std::pair<EntryKey, std::vector<const CellCurve*>>> ByEntry(const std::vector<CellCurve>& curves) {
  std::vector<std::pair<EntryKey, std::vector<const CellCurve*>>> groups;
  for (const CellCurve& c : curves) {
    const EntryKey key{c.task, c.obs, c.policy};
    auto it = std::find_if(groups.begin(), groups.end(), [&](const auto& g) { return g.first == key; });
    if (it == groups.end()) {
      groups.push_back({key, {}});
      it = groups.end() - 1;
    }
    it->second.push_back(&c);
  }
  return groups;
}

}  // namespace

CellCurve ReadCellCurve(const std::string& path) {
  CellCurve curve;
  ForEachJsonLine(path, "a train_log.jsonl line", [&](const Json& line, int) {
    if (line.contains("validation_eval")) {
      CurvePoint p;
      p.step = line.at("step").get<int64_t>();
      p.train_s = NumberOrNaN(line.at("train_s"));
      p.wall_s = NumberOrNaN(line.at("wall_s"));
      p.eval = EvalFromJson(line.at("validation_eval"));
      curve.points.push_back(std::move(p));
    } else if (line.contains("train_loss") && !line.at("train_loss").is_null()) {
      curve.loss.emplace_back(line.at("step").get<int64_t>(), line.at("train_loss").get<double>());
    }
  });
  return curve;
}

std::vector<CellCurve> ReadCurves(const std::string& dir, const std::vector<CellStatus>& cells) {
  std::vector<CellCurve> curves;
  for (const CellStatus& c : cells) {
    if (IsReferenceKind(c.policy_kind)) continue;
    const std::string path = dir + "/cells/" + c.cell + "/checkpoint/train_log.jsonl";
    if (!FileExists(path)) continue;
    CellCurve curve = ReadCellCurve(path);
    curve.task = c.task;
    curve.obs = c.obs;
    curve.policy = c.policy;
    curve.train_seed = c.train_seed;
    curves.push_back(std::move(curve));
  }
  return curves;
}

std::map<EntryKey, ValidationColumn> ValidationLastMeans(const std::vector<CellCurve>& curves, int last,
                                                         SuccessMetric success) {
  std::map<EntryKey, ValidationColumn> out;
  for (const CellCurve& c : curves) {
    if (c.points.empty()) continue;
    const std::size_t n = std::min<std::size_t>(std::max(last, 1), c.points.size());
    double sum = 0.0;
    for (std::size_t i = c.points.size() - n; i < c.points.size(); ++i) sum += SuccessOf(c.points[i].eval, success);
    ValidationColumn& col = out[{c.task, c.obs, c.policy}];
    col.seeds.push_back(c.train_seed);
    col.seed_means.push_back(sum / static_cast<double>(n));
  }
  for (auto& [key, col] : out) col.stats = MeanAndTInterval(col.seed_means);
  return out;
}

std::string FormatCurvesCsv(const std::vector<CellCurve>& curves) {
  std::vector<const CellCurve*> all;
  for (const CellCurve& c : curves) all.push_back(&c);
  const std::vector<std::string> metrics = MetricNames(all);
  std::string csv = "task,obs,policy,train_seed,step,train_s,wall_s,episodes,success_once,success_at_end";
  for (const std::string& m : metrics) csv += "," + m;
  csv += "\n";
  for (const CellCurve& c : curves) {
    for (const CurvePoint& p : c.points) {
      csv += c.task + "," + c.obs + "," + c.policy + "," + std::to_string(c.train_seed) + "," +
             std::to_string(p.step) + "," + CsvNumber(p.train_s) + "," + CsvNumber(p.wall_s) + "," +
             std::to_string(p.eval.episodes) + "," + CsvNumber(p.eval.success_once) + "," +
             CsvNumber(p.eval.success_at_end);
      for (const std::string& m : metrics) {
        const auto it = p.eval.metrics.find(m);
        csv += "," + (it == p.eval.metrics.end() ? std::string() : CsvNumber(it->second));
      }
      csv += "\n";
    }
  }
  return csv;
}

void WriteCurvePlots(const std::string& dir, const std::vector<CellCurve>& curves, SuccessMetric success) {
  constexpr int kW = 640, kH = 360;
  for (const auto& by_entry : ByEntry(curves)) {
    const auto& [task, obs, policy] = by_entry.first;
    const auto& seeds = by_entry.second;  // not a structured binding: lambdas capture it (clang 14)
    bool any = false;
    for (const CellCurve* c : seeds) any = any || !c->points.empty();
    if (!any) continue;
    const std::string entry = policy + ", " + task + " (" + obs + ")";
    const std::string name = EnumName(success);
    auto pair = [&](const std::string& what, const std::string& y_label,
                    const std::function<double(const InTrainingEval&)>& y, const std::vector<double>& include) {
      return std::vector<RgbImage>{Panel(seeds, what + ", " + entry, y_label, false, y, kW, kH, include),
                                   Panel(seeds, what + ", " + entry, y_label, true, y, kW, kH, include)};
    };
    std::vector<std::vector<RgbImage>> rows;
    rows.push_back(pair("validation " + name, name + " rate",
                        [&](const InTrainingEval& e) { return SuccessOf(e, success); }, {0.0, 1.0}));
    for (const std::string& m : MetricNames(seeds)) {
      rows.push_back(pair("validation " + m, "mean " + m + " at the end", [m](const InTrainingEval& e) {
        const auto it = e.metrics.find(m);
        return it == e.metrics.end() ? kNaN : it->second;
      }, {}));
    }
    rows.push_back({LossPanel(seeds, "training loss, " + entry, 2 * kW, kH)});
    WritePng(ComposePanels(rows, 2 * kW), dir + "/" + task + "_" + obs + "_" + policy + ".png");
  }
}

}  // namespace difftop
