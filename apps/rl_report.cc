#include "apps/rl_report.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <tuple>

#include "core/atomic_file.h"
#include "core/errors.h"
#include "core/format.h"
#include "core/json_io.h"
#include "core/paths.h"
#include "perception/plot.h"

namespace difftop {
namespace {

using RowKey = std::tuple<std::string, std::string, std::string>;  // (task, obs, agent)

std::string CsvNumber(double x) { return std::isfinite(x) ? FormatShortest(x) : ""; }

double MeanOrNaN(const std::vector<double>& x) {
  if (x.empty()) return kNaN;
  double s = 0.0;
  for (double v : x) s += v;
  return s / static_cast<double>(x.size());
}

double SuccessOf(const RlEvalPoint& p, SuccessMetric m) {
  return m == SuccessMetric::kSuccessOnce ? p.success_once : p.success_at_end;
}

// "12.3 [10.1, 14.5] (5 seeds)"; one value: "12.3 (1 seed)"; none: "-". unit: a rate, whose interval is
// clipped to [0, 1] as the imitation tables' (the CSV keeps the unclipped ends).
std::string StatsText(const SeedStats& s, int digits, bool unit = false) {
  if (s.n == 0) return "-";
  std::string text = FormatFixed(s.mean, digits);
  if (s.n >= 2) {
    const double lo = unit ? std::max(0.0, s.ci.lo) : s.ci.lo;
    const double hi = unit ? std::min(1.0, s.ci.hi) : s.ci.hi;
    text += " [" + FormatFixed(lo, digits) + ", " + FormatFixed(hi, digits) + "]";
  }
  return text + " (" + std::to_string(s.n) + (s.n == 1 ? " seed)" : " seeds)");
}

std::string StepText(int64_t s) {
  if (s % 1000 == 0) return std::to_string(s / 1000) + "k";
  return std::to_string(s);
}

// The seed's first validation evaluation at env_step >= s (nullptr: none yet).
const RlEvalPoint* EvalAt(const RlCellLog& log, int64_t s) {
  for (const RlEvalPoint& p : log.evals) {
    if (p.env_step >= s) return &p;
  }
  return nullptr;
}

// Per cell, the final evaluation: (mean return, success rate) over its test episodes.
std::map<std::string, std::pair<double, double>> TestMeans(const std::vector<BenchEpisode>& episodes,
                                                           SuccessMetric success, int* most_episodes) {
  std::map<std::string, std::vector<const BenchEpisode*>> by_cell;
  for (const BenchEpisode& e : episodes) {
    by_cell[e.record.task + "/" + e.record.obs + "/" + e.policy + "/seed" + std::to_string(e.train_seed)]
        .push_back(&e);
  }
  std::map<std::string, std::pair<double, double>> out;
  *most_episodes = 0;
  for (const auto& [id, list] : by_cell) {
    double ret = 0.0, succ = 0.0;
    for (const BenchEpisode* e : list) {
      const auto it = e->record.metrics.find("return");
      ret += it == e->record.metrics.end() ? kNaN : it->second;
      succ += IsSuccess(e->record, success) ? 1.0 : 0.0;
    }
    const double n = static_cast<double>(list.size());
    out[id] = {ret / n, succ / n};
    *most_episodes = std::max(*most_episodes, static_cast<int>(list.size()));
  }
  return out;
}

// "+1.2 [-0.3, +2.7] (5 seeds)": a signed difference; none: "-".
std::string DiffText(const SeedStats& s, int digits) {
  if (s.n == 0) return "-";
  const auto sign = [digits](double x) { return (x >= 0.0 ? "+" : "") + FormatFixed(x, digits); };
  std::string text = sign(s.mean);
  if (s.n >= 2) text += " [" + sign(s.ci.lo) + ", " + sign(s.ci.hi) + "]";
  return text + " (" + std::to_string(s.n) + (s.n == 1 ? " seed)" : " seeds)");
}

// The header and rule of a table of return or success: task, obs, `third`, one column per report step
// (validation) and the final one (test).
std::string TableHeader(const RlTable& t, const std::string& third, bool success) {
  const std::string what = success ? "success" : "return";
  std::string s = "| task | obs | " + third + " |";
  std::string rule = "|---|---|---|";
  for (const int64_t step : t.report_steps) {
    s += " " + what + " @ " + StepText(step) + " (validation) |";
    rule += "---|";
  }
  return s + " final " + what + " (test) |\n" + rule + "---|\n";
}

// The paired-difference table of return or success, one line per (task, obs, a - b).
std::string PairedTable(const RlTable& t, bool success) {
  const int digits = success ? 2 : 1;
  std::string s = TableHeader(t, "a - b", success);
  for (const RlPaired& d : t.paired) {
    s += "| " + d.task + " | " + d.obs + " | " + d.a + " - " + d.b + " |";
    for (const SeedStats& st : success ? d.success_at : d.return_at) s += " " + DiffText(st, digits) + " |";
    s += " " + DiffText(success ? d.test_success : d.test_return, digits) + " |\n";
  }
  return s;
}

// The lines of the markdown table of `what` (return or success) with its report-step columns.
std::string SectionTable(const RlTable& t, bool success) {
  const int digits = success ? 2 : 1;
  std::string s = TableHeader(t, "agent", success);
  for (const RlRow& r : t.rows) {
    s += "| " + r.task + " | " + r.obs + " | " + r.agent + " |";
    const std::vector<SeedStats>& at = success ? r.success_at : r.return_at;
    for (const SeedStats& st : at) s += " " + StatsText(st, digits, success) + " |";
    std::string final_text = StatsText(success ? r.test_success : r.test_return, digits, success);
    if (r.failed > 0)
      final_text += ", " + std::to_string(r.failed) + "/" + std::to_string(r.cells) + " failed";
    if (r.pending > 0)
      final_text += ", " + std::to_string(r.pending) + "/" + std::to_string(r.cells) + " pending";
    s += " " + final_text + " |\n";
  }
  return s;
}

std::string ComputeSection(const RlTable& t) {
  std::string s =
      "| task | obs | agent | act_ms (per planned action) | update_ms (per update) "
      "|\n|---|---|---|---|---|\n";
  std::map<std::string, std::pair<std::vector<double>, std::vector<double>>> per_agent;
  std::vector<std::string> agents;
  for (const RlRow& r : t.rows) {
    s += "| " + r.task + " | " + r.obs + " | " + r.agent + " | " + StatsText(r.act_ms, 2) + " | " +
         StatsText(r.update_ms, 2) + " |\n";
    if (!per_agent.count(r.agent)) agents.push_back(r.agent);
    auto& [act, upd] = per_agent[r.agent];
    if (r.act_ms.n > 0) act.push_back(r.act_ms.mean);
    if (r.update_ms.n > 0) upd.push_back(r.update_ms.mean);
  }
  for (const std::string& a : agents) {
    s += "| all tasks (mean of the rows) | | " + a + " | " + FormatFixed(MeanOrNaN(per_agent[a].first), 2) +
         " | " + FormatFixed(MeanOrNaN(per_agent[a].second), 2) + " |\n";
  }
  return s;
}

constexpr int kPanelWidth = 640, kPanelHeight = 360;

// Learning-curve panel: mean and interval ends of every agent's curve.
RgbImage CurvePanel(const std::vector<const RlCurve*>& curves, bool success, bool against_wall,
                    const std::string& title) {
  LinePlot plot;
  plot.title = title;
  plot.x_label = against_wall ? "wall time of the run (s)" : "environment steps";
  plot.y_label = success ? "success rate (validation)" : "return (validation)";
  if (success) plot.y_include = {0.0, 1.0};
  for (const RlCurve* c : curves) {
    LineSeries mean{c->agent + " mean", {}, {}}, lo{c->agent + " 95% t lo", {}, {}},
        hi{c->agent + " 95% t hi", {}, {}};
    for (const RlCurvePoint& p : c->points) {
      const SeedStats& st = success ? p.success : p.ret;
      const double x = against_wall ? p.wall_s : p.env_step;
      for (LineSeries* line : {&mean, &lo, &hi}) line->x.push_back(x);
      mean.y.push_back(st.mean);
      lo.y.push_back(success ? std::max(0.0, st.ci.lo) : st.ci.lo);
      hi.y.push_back(success ? std::min(1.0, st.ci.hi) : st.ci.hi);
    }
    plot.series.push_back(std::move(mean));
    plot.series.push_back(std::move(lo));
    plot.series.push_back(std::move(hi));
  }
  return RenderLinePlot(plot, kPanelWidth, kPanelHeight);
}

void WriteRlCurvePlots(const std::string& dir, const std::vector<RlCurve>& curves) {
  std::vector<std::pair<std::string, std::string>> groups;  // (task, obs), in order
  for (const RlCurve& c : curves) {
    if (std::find(groups.begin(), groups.end(), std::make_pair(c.task, c.obs)) == groups.end())
      groups.emplace_back(c.task, c.obs);
  }
  for (const auto& [task, obs] : groups) {
    std::vector<const RlCurve*> in;
    for (const RlCurve& c : curves) {
      if (c.task == task && c.obs == obs && !c.points.empty()) in.push_back(&c);
    }
    if (in.empty()) continue;
    const std::string name = task + " (" + obs + ")";
    const std::vector<std::vector<RgbImage>> rows = {
        {CurvePanel(in, false, false, "return, " + name), CurvePanel(in, false, true, "return, " + name)},
        {CurvePanel(in, true, false, "success, " + name), CurvePanel(in, true, true, "success, " + name)}};
    WritePng(ComposePanels(rows, 2 * kPanelWidth), dir + "/rl_" + task + "_" + obs + ".png");
  }
}

}  // namespace

RlCellLog ReadRlCellLog(const std::string& path) {
  RlCellLog log;
  std::vector<double> act, upd;
  ForEachJsonLine(path, "a train_log.jsonl line of `difftop rl`", [&](const Json& line, int) {
    log.env_steps = line.at("env_step").get<int64_t>();
    log.wall_s = NumberOrNaN(line.at("wall_s"));
    if (line.contains("act_ms") && !line.at("act_ms").is_null())
      act.push_back(NumberOrNaN(line.at("act_ms")));
    if (line.contains("update_ms") && !line.at("update_ms").is_null())
      upd.push_back(NumberOrNaN(line.at("update_ms")));
    if (!line.contains("eval_return")) return;
    RlEvalPoint p;
    p.env_step = log.env_steps;
    p.wall_s = log.wall_s;
    p.ret = NumberOrNaN(line.at("eval_return"));
    p.success_at_end = NumberOrNaN(line.at("eval_success"));
    p.success_once = NumberOrNaN(line.at("eval_success_once"));
    log.evals.push_back(p);
  });
  log.act_ms = MeanOrNaN(act);
  log.update_ms = MeanOrNaN(upd);
  return log;
}

RlTable BuildRlTable(const std::vector<CellStatus>& cells, const std::vector<RlCellLog>& logs,
                     const std::vector<BenchEpisode>& episodes, const std::vector<int64_t>& report_steps,
                     SuccessMetric success) {
  RlTable t;
  t.report_steps = report_steps;
  t.success = success;
  const std::map<std::string, std::pair<double, double>> tests =
      TestMeans(episodes, success, &t.test_episodes);
  std::map<std::string, const RlCellLog*> log_of;
  for (const RlCellLog& l : logs)
    log_of[l.task + "/" + l.obs + "/" + l.agent + "/seed" + std::to_string(l.seed)] = &l;
  // Per row, the per-seed values in cell order.
  struct Values {
    std::vector<std::vector<double>> ret_at, succ_at;
    std::vector<double> test_ret, test_succ, act, upd;
    // The same values by training seed, for the paired differences.
    std::vector<std::map<uint64_t, double>> ret_at_seed, succ_at_seed;
    std::map<uint64_t, double> test_ret_seed, test_succ_seed;
  };
  std::map<RowKey, Values> values;
  std::map<RowKey, std::size_t> row_index;
  for (const CellStatus& c : cells) {
    const RowKey key{c.task, c.obs, c.policy};
    if (!row_index.count(key)) {
      row_index[key] = t.rows.size();
      RlRow row;
      row.task = c.task;
      row.obs = c.obs;
      row.agent = c.policy;
      t.rows.push_back(row);
      values[key].ret_at.resize(report_steps.size());
      values[key].succ_at.resize(report_steps.size());
      values[key].ret_at_seed.resize(report_steps.size());
      values[key].succ_at_seed.resize(report_steps.size());
    }
    RlRow& row = t.rows[row_index[key]];
    Values& v = values[key];
    ++row.cells;
    if (c.status == CellState::kFailed) {
      ++row.failed;
      t.failures.push_back(c);
    }
    if (c.status == CellState::kPending) ++row.pending;
    if (const auto it = log_of.find(c.cell); it != log_of.end()) {
      const RlCellLog& l = *it->second;
      for (std::size_t j = 0; j < report_steps.size(); ++j) {
        if (const RlEvalPoint* p = EvalAt(l, report_steps[j])) {
          v.ret_at[j].push_back(p->ret);
          v.succ_at[j].push_back(SuccessOf(*p, success));
          v.ret_at_seed[j][c.train_seed] = p->ret;
          v.succ_at_seed[j][c.train_seed] = SuccessOf(*p, success);
        }
      }
      if (std::isfinite(l.act_ms)) v.act.push_back(l.act_ms);
      if (std::isfinite(l.update_ms)) v.upd.push_back(l.update_ms);
    }
    if (const auto it = tests.find(c.cell); it != tests.end() && c.status == CellState::kOk) {
      v.test_ret.push_back(it->second.first);
      v.test_succ.push_back(it->second.second);
      v.test_ret_seed[c.train_seed] = it->second.first;
      v.test_succ_seed[c.train_seed] = it->second.second;
    }
  }
  for (RlRow& row : t.rows) {
    const Values& v = values[{row.task, row.obs, row.agent}];
    for (std::size_t j = 0; j < report_steps.size(); ++j) {
      row.return_at.push_back(MeanAndTInterval(v.ret_at[j]));
      row.success_at.push_back(MeanAndTInterval(v.succ_at[j]));
    }
    row.test_return = MeanAndTInterval(v.test_ret);
    row.test_success = MeanAndTInterval(v.test_succ);
    row.act_ms = MeanAndTInterval(v.act);
    row.update_ms = MeanAndTInterval(v.upd);
  }
  // Paired differences: every later agent of a (task, obs) minus its first, over the seeds both have.
  const auto paired = [](const std::map<uint64_t, double>& a, const std::map<uint64_t, double>& b) {
    std::vector<double> d;
    for (const auto& [seed, x] : a) {
      if (const auto it = b.find(seed); it != b.end()) d.push_back(x - it->second);
    }
    return MeanAndTInterval(d);
  };
  for (std::size_t i = 0; i < t.rows.size(); ++i) {
    const RlRow& a = t.rows[i];
    const RlRow* b = nullptr;
    for (std::size_t k = 0; k < i && b == nullptr; ++k) {
      if (t.rows[k].task == a.task && t.rows[k].obs == a.obs) b = &t.rows[k];
    }
    if (b == nullptr) continue;
    const Values& va = values[{a.task, a.obs, a.agent}];
    const Values& vb = values[{b->task, b->obs, b->agent}];
    RlPaired d;
    d.task = a.task;
    d.obs = a.obs;
    d.a = a.agent;
    d.b = b->agent;
    for (std::size_t j = 0; j < report_steps.size(); ++j) {
      d.return_at.push_back(paired(va.ret_at_seed[j], vb.ret_at_seed[j]));
      d.success_at.push_back(paired(va.succ_at_seed[j], vb.succ_at_seed[j]));
    }
    d.test_return = paired(va.test_ret_seed, vb.test_ret_seed);
    d.test_success = paired(va.test_succ_seed, vb.test_succ_seed);
    t.paired.push_back(std::move(d));
  }
  return t;
}

std::string FormatRlTableMarkdown(const RlTable& t, const SuiteConfig& suite) {
  int cells = 0, pending = 0;
  for (const RlRow& r : t.rows) {
    cells += r.cells;
    pending += r.pending;
  }
  std::string md = "# Results of RL suite `" + suite.name + "`\n\n";
  if (!suite.description.empty()) md += suite.description + "\n\n";
  if (pending > 0) {
    md += "**Partial**: " + std::to_string(pending) + " of " + std::to_string(cells) +
          " cells have no result yet.\n\n";
  }
  md +=
      "Rule: every entry is the mean over training seeds with its 95% Student-t interval over seeds "
      "[lo, hi] (n seeds; one seed: no interval; success intervals clipped to [0, 1]). `@ S (validation)`: the RL loop's in-training evaluation "
      "on the task's validation seeds (loop.eval_episodes episodes without exploration), each seed's first "
      "at or after S environment steps: learning-curve points, not results. `final (test)`: the final "
      "agent (after the last training step, nothing selected) evaluated once on the first " +
      std::to_string(t.test_episodes) +
      " test seeds of the task (its eval split; `difftop rl --final-eval-episodes`, eval.json): the only "
      "test-seed numbers (docs/protocol.md rule 1). Return: the sum of the task's reward over the episode's "
      "control steps. Success: `" +
      std::string(EnumName(t.success)) + "`.\n\n";
  md += "## Return\n\n" + SectionTable(t, false) + "\n";
  md += "## Success (" + std::string(EnumName(t.success)) + ")\n\n" + SectionTable(t, true) + "\n";
  if (!t.paired.empty()) {
    md += "## Paired differences\n\n"
          "Each agent minus the first agent of its task (the suite's first policy entry), per training seed "
          "(the same seed index, so the same validation and test seeds), over the seeds both have: mean "
          "[95% Student-t interval over seeds] (n seeds). Positive: a is ahead of b. "
          "`@ S (validation)` as above; `final (test)` on the test seeds.\n\n" +
          PairedTable(t, false) + "\n" + PairedTable(t, true) + "\n";
  }
  md += "## Compute (wall-clock ms, measured while training; mean over cells with its t-interval)\n\n" +
        ComputeSection(t) + "\n";
  if (!t.failures.empty()) {
    md += "## Failed cells\n\n";
    for (const CellStatus& f : t.failures) md += "- " + f.cell + ": " + FirstLine(f.error) + "\n";
  }
  return md;
}

std::string FormatRlTableCsv(const RlTable& t) {
  std::vector<std::string> whats;
  for (const int64_t s : t.report_steps) whats.push_back("val_return@" + std::to_string(s));
  for (const int64_t s : t.report_steps) whats.push_back("val_success@" + std::to_string(s));
  for (const char* w : {"test_return", "test_success", "act_ms", "update_ms"}) whats.push_back(w);
  std::string csv = "task,obs,agent,cells,failed,pending";
  for (const std::string& w : whats) csv += "," + w + " mean," + w + " t_lo," + w + " t_hi," + w + " seeds";
  csv += "\n";
  for (const RlRow& r : t.rows) {
    std::vector<const SeedStats*> stats;
    for (const SeedStats& s : r.return_at) stats.push_back(&s);
    for (const SeedStats& s : r.success_at) stats.push_back(&s);
    for (const SeedStats* s : {&r.test_return, &r.test_success, &r.act_ms, &r.update_ms}) stats.push_back(s);
    csv += r.task + "," + r.obs + "," + r.agent + "," + std::to_string(r.cells) + "," +
           std::to_string(r.failed) + "," + std::to_string(r.pending);
    for (const SeedStats* s : stats) {
      csv += "," + CsvNumber(s->mean) + "," + CsvNumber(s->ci.lo) + "," + CsvNumber(s->ci.hi) + "," +
             std::to_string(s->n);
    }
    csv += "\n";
  }
  return csv;
}

std::vector<RlCurve> BuildRlCurves(const std::vector<RlCellLog>& logs, SuccessMetric success) {
  std::vector<RlCurve> curves;
  std::map<RowKey, std::vector<const RlCellLog*>> seeds;
  for (const RlCellLog& l : logs) {
    const RowKey key{l.task, l.obs, l.agent};
    if (!seeds.count(key)) curves.push_back({l.task, l.obs, l.agent, {}});
    seeds[key].push_back(&l);
  }
  for (RlCurve& c : curves) {
    const std::vector<const RlCellLog*>& in = seeds[{c.task, c.obs, c.agent}];
    std::size_t most = 0;
    for (const RlCellLog* l : in) most = std::max(most, l->evals.size());
    for (std::size_t k = 0; k < most; ++k) {
      std::vector<double> steps, walls, rets, succs;
      for (const RlCellLog* l : in) {
        if (k >= l->evals.size()) continue;
        steps.push_back(static_cast<double>(l->evals[k].env_step));
        walls.push_back(l->evals[k].wall_s);
        rets.push_back(l->evals[k].ret);
        succs.push_back(SuccessOf(l->evals[k], success));
      }
      c.points.push_back({static_cast<int>(k), MeanOrNaN(steps), MeanOrNaN(walls), MeanAndTInterval(rets),
                          MeanAndTInterval(succs)});
    }
  }
  return curves;
}

std::string FormatRlCurvesCsv(const std::vector<RlCurve>& curves) {
  std::string csv =
      "task,obs,agent,eval_index,seeds,env_step,wall_s,return_mean,return_t_lo,return_t_hi,success_mean,"
      "success_t_lo,success_t_hi\n";
  for (const RlCurve& c : curves) {
    for (const RlCurvePoint& p : c.points) {
      csv += c.task + "," + c.obs + "," + c.agent + "," + std::to_string(p.index) + "," +
             std::to_string(p.ret.n) + "," + CsvNumber(p.env_step) + "," + CsvNumber(p.wall_s) + "," +
             CsvNumber(p.ret.mean) + "," + CsvNumber(p.ret.ci.lo) + "," + CsvNumber(p.ret.ci.hi) + "," +
             CsvNumber(p.success.mean) + "," + CsvNumber(p.success.ci.lo) + "," + CsvNumber(p.success.ci.hi) +
             "\n";
    }
  }
  return csv;
}

void WriteRlReport(const std::string& dir, const SuiteConfig& suite) {
  const std::string cells_path = dir + "/cells.jsonl";
  const std::vector<CellStatus> cells =
      FileExists(cells_path) ? ReadCellStatuses(cells_path) : std::vector<CellStatus>{};
  const std::vector<BenchEpisode> episodes = ReadBenchEpisodes(dir + "/episodes.jsonl");
  std::vector<RlCellLog> logs;
  for (const CellStatus& c : cells) {
    const std::string path = dir + "/cells/" + c.cell + "/checkpoint/train_log.jsonl";
    if (!FileExists(path)) continue;
    RlCellLog log = ReadRlCellLog(path);
    log.task = c.task;
    log.obs = c.obs;
    log.agent = c.policy;
    log.seed = c.train_seed;
    logs.push_back(std::move(log));
  }
  const std::vector<int64_t> steps = suite.rl ? suite.rl->report_steps : std::vector<int64_t>{};
  const RlTable table = BuildRlTable(cells, logs, episodes, steps, suite.success);
  WriteFileAtomic(dir + "/table.md", FormatRlTableMarkdown(table, suite));
  WriteFileAtomic(dir + "/table.csv", FormatRlTableCsv(table));
  const std::vector<RlCurve> curves = BuildRlCurves(logs, suite.success);
  if (curves.empty()) return;
  MakeDirs(dir + "/curves");
  WriteFileAtomic(dir + "/curves/rl_curves.csv", FormatRlCurvesCsv(curves));
  WriteRlCurvePlots(dir + "/curves", curves);
}

}  // namespace difftop
