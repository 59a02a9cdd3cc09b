#include "apps/report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <set>
#include <stdexcept>

#include "apps/suite.h"
#include "core/errors.h"
#include "core/paths.h"
#include "core/progress.h"
#include "perception/plot.h"

namespace difftop {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string Fixed(double x, int digits) {
  if (!std::isfinite(x)) return "-";
  char buf[48];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, x);
  std::string s = buf;
  if (s[0] == '-' && s.find_first_not_of("-0.") == std::string::npos) s.erase(0, 1);  // no "-0.000"
  return s;
}

// Durations for timing tables: tenths of a second below 10 s, else ProgressBar's "3m07s".
std::string Duration(double seconds) {
  if (std::isfinite(seconds) && seconds < 10.0) return Fixed(seconds, 1) + "s";
  return ProgressBar::FormatDuration(seconds);
}

double JsonNumberOrNaN(const Json& j) { return j.is_null() ? kNaN : j.as_double(); }

// One line for a Markdown table cell or list item.
std::string OneLine(const std::string& s, std::size_t max_chars = 400) {
  std::string out;
  for (char c : s) {
    if (c == '\n') {
      if (!out.empty() && out.back() != ' ') out += " / ";
    } else if (c == '|') {
      out += "\\|";
    } else {
      out += c;
    }
  }
  if (out.size() > max_chars) out = out.substr(0, max_chars) + "...";
  return out;
}

std::string CsvField(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

std::string CsvNumber(double x) { return std::isfinite(x) ? FormatShortestDouble(x) : ""; }

std::string CellIdOf(const std::string& task, const std::string& obs, const std::string& policy,
                     uint64_t seed) {
  return task + "/" + obs + "/" + policy + "/seed" + std::to_string(seed);
}

}  // namespace

Json BenchEpisodeToJson(const BenchEpisode& e) {
  const Json base = EpisodeToJson(e.record);
  Json j = Json::Object();
  j.Set("task", e.record.task).Set("obs", e.record.obs).Set("policy", e.policy);
  j.Set("policy_kind", e.policy_kind).Set("train_seed", e.train_seed);
  for (const auto& [key, value] : base.members()) {
    if (key == "task" || key == "obs" || key == "policy" || key == "ms_per_action") continue;
    j.Set(key, value);
  }
  return j;
}

BenchEpisode BenchEpisodeFromJson(const Json& j) {
  static const std::set<std::string> fixed = {
      "task",   "obs",          "policy",         "policy_kind", "train_seed",
      "seed",   "success_once", "success_at_end", "steps",       "numerical_failures",
      "failure"};
  BenchEpisode e;
  EpisodeRecord& r = e.record;
  r.task = j.at("task").as_string();
  r.obs = j.at("obs").as_string();
  e.policy = j.at("policy").as_string();
  e.policy_kind = j.at("policy_kind").as_string();
  r.policy = e.policy_kind;
  e.train_seed = static_cast<uint64_t>(j.at("train_seed").as_int64());
  r.seed = static_cast<uint64_t>(j.at("seed").as_int64());
  r.success_once = j.at("success_once").as_bool();
  r.success_at_end = j.at("success_at_end").as_bool();
  r.steps = static_cast<int>(j.at("steps").as_int64());
  r.numerical_failures = j.at("numerical_failures").as_int64();
  r.failure = j.at("failure").is_null() ? "" : j.at("failure").as_string();
  for (const auto& [key, value] : j.members()) {
    if (fixed.count(key)) continue;
    const double v = JsonNumberOrNaN(value);
    if (key.rfind("max_", 0) == 0) {
      r.max_metrics[key.substr(4)] = v;
    } else {
      r.metrics[key] = v;
    }
  }
  return e;
}

std::vector<BenchEpisode> ReadBenchEpisodes(const std::string& path) {
  std::vector<BenchEpisode> out;
  const std::vector<Json> lines = ReadJsonLines(path);
  for (std::size_t i = 0; i < lines.size(); ++i) {
    try {
      out.push_back(BenchEpisodeFromJson(lines[i]));
    } catch (const std::invalid_argument& e) {
      throw DataError({path, static_cast<int>(i + 1), 1},
                      std::string("not a benchmark episode: ") + e.what());
    }
  }
  return out;
}

Json CellStatusToJson(const CellStatus& s) {
  Json j = Json::Object();
  j.Set("cell", s.cell).Set("task", s.task).Set("obs", s.obs).Set("policy", s.policy);
  j.Set("policy_kind", s.policy_kind).Set("train_seed", s.train_seed).Set("status", s.status);
  j.Set("error", s.error.empty() ? Json() : Json(s.error));
  return j;
}

CellStatus CellStatusFromJson(const Json& j) {
  CellStatus s;
  s.cell = j.at("cell").as_string();
  s.task = j.at("task").as_string();
  s.obs = j.at("obs").as_string();
  s.policy = j.at("policy").as_string();
  s.policy_kind = j.at("policy_kind").as_string();
  s.train_seed = static_cast<uint64_t>(j.at("train_seed").as_int64());
  s.status = j.at("status").as_string();
  s.error = j.at("error").is_null() ? "" : j.at("error").as_string();
  return s;
}

std::vector<CellStatus> ReadCellStatuses(const std::string& path) {
  std::vector<CellStatus> out;
  const std::vector<Json> lines = ReadJsonLines(path);
  for (std::size_t i = 0; i < lines.size(); ++i) {
    try {
      out.push_back(CellStatusFromJson(lines[i]));
    } catch (const std::invalid_argument& e) {
      throw DataError({path, static_cast<int>(i + 1), 1}, std::string("not a cell status: ") + e.what());
    }
  }
  return out;
}

ResultsTable BuildResultsTable(const std::vector<BenchEpisode>& episodes,
                               const std::vector<CellStatus>& cells, const std::string& success) {
  if (success != "success_once" && success != "success_at_end") {
    throw std::invalid_argument("BuildResultsTable: success must be success_once or success_at_end, not '" +
                                success + "'");
  }
  ResultsTable t;
  t.success = success;
  // Rows and columns in order of first appearance (cells.jsonl is in suite order), columns grouped by
  // observation mode.
  std::vector<std::string> obs_order;
  std::vector<std::pair<std::string, std::string>> columns;
  auto see = [&](const std::string& task, const std::string& obs, const std::string& policy,
                 const std::string& kind) {
    if (std::find(t.tasks.begin(), t.tasks.end(), task) == t.tasks.end()) t.tasks.push_back(task);
    if (std::find(obs_order.begin(), obs_order.end(), obs) == obs_order.end()) obs_order.push_back(obs);
    const std::pair<std::string, std::string> col{policy, obs};
    if (std::find(columns.begin(), columns.end(), col) == columns.end()) columns.push_back(col);
    t.column_kinds[col] = kind;
  };
  for (const CellStatus& c : cells) see(c.task, c.obs, c.policy, c.policy_kind);
  for (const BenchEpisode& e : episodes) see(e.record.task, e.record.obs, e.policy, e.policy_kind);
  for (const std::string& obs : obs_order) {
    for (const auto& col : columns) {
      if (col.second == obs) t.columns.push_back(col);
    }
  }
  auto column_index = [&](const std::string& policy, const std::string& obs) {
    const auto it = std::find(t.columns.begin(), t.columns.end(), std::make_pair(policy, obs));
    return static_cast<int>(it - t.columns.begin());
  };

  struct SeedCount {
    int n = 0, k = 0;
  };
  std::map<std::pair<std::string, int>, std::map<uint64_t, SeedCount>> per_seed;
  std::map<std::pair<std::string, int>, std::map<std::string, std::vector<double>>> metrics, max_metrics;
  std::map<std::string, std::set<std::string>> task_metrics;
  for (const BenchEpisode& e : episodes) {
    const std::pair<std::string, int> key{e.record.task, column_index(e.policy, e.record.obs)};
    TableEntry& entry = t.entries[key];
    const bool ok = success == "success_once" ? e.record.success_once : e.record.success_at_end;
    ++entry.episodes;
    entry.successes += ok ? 1 : 0;
    SeedCount& sc = per_seed[key][e.train_seed];
    ++sc.n;
    sc.k += ok ? 1 : 0;
    for (const auto& [name, v] : e.record.metrics) {
      task_metrics[e.record.task].insert(name);
      if (std::isfinite(v)) metrics[key][name].push_back(v);
    }
    for (const auto& [name, v] : e.record.max_metrics) {
      if (std::isfinite(v)) max_metrics[key][name].push_back(v);
    }
  }
  if (cells.empty()) {
    for (const auto& [key, seeds] : per_seed) t.entries[key].cells = static_cast<int>(seeds.size());
  }
  for (const CellStatus& c : cells) {
    TableEntry& entry = t.entries[{c.task, column_index(c.policy, c.obs)}];
    ++entry.cells;
    ++t.planned_cells;
    if (c.status == "failed") {
      ++entry.failed_cells;
      t.failures.push_back(c);
    } else if (c.status == "pending") {
      ++entry.pending_cells;
      ++t.pending_cells;
    }
  }
  for (auto& [key, entry] : t.entries) {
    entry.ci = WilsonInterval(entry.successes, entry.episodes);
    for (const auto& [seed, sc] : per_seed[key]) {
      entry.seed_rates.push_back(static_cast<double>(sc.k) / sc.n);
    }
    entry.seed_mean = Mean(entry.seed_rates);
    if (entry.seed_rates.size() >= 2) {
      double ss = 0.0;
      for (double r : entry.seed_rates) ss += (r - entry.seed_mean) * (r - entry.seed_mean);
      entry.seed_std = std::sqrt(ss / static_cast<double>(entry.seed_rates.size() - 1));
    } else {
      entry.seed_std = kNaN;
    }
    for (const auto& [name, v] : metrics[key]) entry.mean_metrics[name] = Mean(v);
    for (const auto& [name, v] : max_metrics[key]) entry.mean_max_metrics[name] = Mean(v);
  }
  for (const auto& [task, names] : task_metrics) t.task_metrics[task] = {names.begin(), names.end()};
  return t;
}

std::string ColumnLabel(const std::pair<std::string, std::string>& column) {
  return column.first + " (" + column.second + ")";
}

std::string FormatRate(const TableEntry& e) {
  return Fixed(e.rate(), 2) + " [" + Fixed(e.ci.lo, 2) + ", " + Fixed(e.ci.hi, 2) + "]";
}

namespace {

// The text of a success entry, with failed / pending seeds said.
std::string EntryText(const TableEntry* e) {
  if (e == nullptr) return "";
  if (e->episodes == 0) {
    if (e->failed_cells > 0 && e->pending_cells == 0) return "failed";
    if (e->pending_cells > 0) return "pending";
    return "-";
  }
  std::string s = FormatRate(*e);
  std::vector<std::string> notes;
  if (e->failed_cells > 0) {
    notes.push_back(std::to_string(e->failed_cells) + "/" + std::to_string(e->cells) + " seeds failed");
  }
  if (e->pending_cells > 0) {
    notes.push_back(std::to_string(e->pending_cells) + "/" + std::to_string(e->cells) + " seeds pending");
  }
  for (std::size_t i = 0; i < notes.size(); ++i) s += (i == 0 ? " (" : ", ") + notes[i];
  return notes.empty() ? s : s + ")";
}

std::string SeedText(const TableEntry* e) {
  if (e == nullptr) return "";
  if (e->seed_rates.empty()) return EntryText(e);
  const int per_seed = static_cast<int>(std::lround(static_cast<double>(e->episodes) / e->seed_rates.size()));
  const std::string n = std::to_string(e->seed_rates.size()) +
                        (e->seed_rates.size() == 1 ? " seed" : " seeds") + " x " + std::to_string(per_seed);
  if (e->seed_rates.size() < 2) return Fixed(e->seed_mean, 2) + " (" + n + ")";
  return Fixed(e->seed_mean, 2) + " ± " + Fixed(e->seed_std, 2) + " (" + n + ")";
}

const TableEntry* Find(const ResultsTable& t, const std::string& task, int col) {
  const auto it = t.entries.find({task, col});
  return it == t.entries.end() ? nullptr : &it->second;
}

std::string HeaderRow(const ResultsTable& t, const std::vector<std::string>& first) {
  std::string s = "|";
  std::string rule = "|";
  for (const std::string& f : first) {
    s += " " + f + " |";
    rule += "---|";
  }
  for (const auto& c : t.columns) {
    s += " " + ColumnLabel(c) + " |";
    rule += "---|";
  }
  return s + "\n" + rule + "\n";
}

}  // namespace

std::string FormatTableMarkdown(const ResultsTable& t, const ReportHeader& h) {
  std::string md = "# Results of suite `" + (h.suite.empty() ? std::string("?") : h.suite) + "`\n\n";
  if (!h.description.empty()) md += OneLine(h.description, 2000) + "\n\n";
  const std::string definition =
      t.success == "success_once"
          ? "`success_once`: the task's success condition held at some control step of the episode"
          : "`success_at_end`: the task's success condition held at the last control step of the episode";
  md += "- Success: " + definition + ".\n";
  md += "- Checkpoint: `" + h.checkpoint +
        "` (the weights at the end of training; no checkpoint selection on evaluation episodes).\n";
  md +=
      "- Each entry pools every evaluation episode of every training seed: success rate "
      "[95% Wilson interval over the pooled episodes]. Evaluation seeds are held out from the "
      "demonstration seeds.\n";
  if (t.pending_cells > 0) {
    md += "- **Partial**: " + std::to_string(t.planned_cells - t.pending_cells) + " of " +
          std::to_string(t.planned_cells) + " cells finished.\n";
  }
  md += "\n" + HeaderRow(t, {"task"});
  for (const std::string& task : t.tasks) {
    md += "| " + task + " |";
    for (std::size_t c = 0; c < t.columns.size(); ++c) md += " " + EntryText(Find(t, task, c)) + " |";
    md += "\n";
  }
  md +=
      "\n## Mean over training seeds\n\nMean of the per-seed success rates ± their standard deviation "
      "(sample, over seeds; seeds x evaluation episodes each).\n\n" +
      HeaderRow(t, {"task"});
  for (const std::string& task : t.tasks) {
    md += "| " + task + " |";
    for (std::size_t c = 0; c < t.columns.size(); ++c) md += " " + SeedText(Find(t, task, c)) + " |";
    md += "\n";
  }
  bool any_metric = false;
  for (const auto& [task, names] : t.task_metrics) any_metric = any_metric || !names.empty();
  if (any_metric) {
    md +=
        "\n## Task metrics\n\nMean over episodes of each metric at the end of the episode (and of its "
        "maximum "
        "over the episode).\n\n" +
        HeaderRow(t, {"task", "metric"});
    for (const std::string& task : t.tasks) {
      const auto it = t.task_metrics.find(task);
      if (it == t.task_metrics.end()) continue;
      for (const std::string& m : it->second) {
        md += "| " + task + " | " + m + " |";
        for (std::size_t c = 0; c < t.columns.size(); ++c) {
          const TableEntry* e = Find(t, task, c);
          std::string text;
          if (e != nullptr && e->mean_metrics.count(m)) {
            text = Fixed(e->mean_metrics.at(m), 3);
            if (e->mean_max_metrics.count(m)) text += " (max " + Fixed(e->mean_max_metrics.at(m), 3) + ")";
          } else if (e != nullptr) {
            text = "-";
          }
          md += " " + text + " |";
        }
        md += "\n";
      }
    }
  }
  if (!t.failures.empty()) {
    md += "\n## Failed cells\n\n";
    for (const CellStatus& f : t.failures) md += "- `" + f.cell + "`: " + OneLine(f.error) + "\n";
  }
  return md;
}

std::string FormatTableCsv(const ResultsTable& t) {
  std::vector<std::string> all_metrics;
  for (const auto& [task, names] : t.task_metrics) {
    for (const std::string& m : names) {
      if (std::find(all_metrics.begin(), all_metrics.end(), m) == all_metrics.end()) all_metrics.push_back(m);
    }
  }
  std::vector<std::vector<std::string>> rows;
  std::vector<std::string> header = {"task"};
  for (const auto& c : t.columns) {
    const std::string l = ColumnLabel(c);
    for (const char* f : {" success", " ci_lo", " ci_hi", " episodes", " failed_seeds"})
      header.push_back(l + f);
    for (const std::string& m : all_metrics) header.push_back(l + " " + m);
  }
  rows.push_back(std::move(header));
  for (const std::string& task : t.tasks) {
    std::vector<std::string> row = {task};
    for (std::size_t c = 0; c < t.columns.size(); ++c) {
      const TableEntry* e = Find(t, task, static_cast<int>(c));
      const bool has = e != nullptr && e->episodes > 0;
      row.push_back(has ? CsvNumber(e->rate()) : "");
      row.push_back(has ? CsvNumber(e->ci.lo) : "");
      row.push_back(has ? CsvNumber(e->ci.hi) : "");
      row.push_back(e != nullptr ? std::to_string(e->episodes) : "");
      row.push_back(e != nullptr ? std::to_string(e->failed_cells) : "");
      for (const std::string& m : all_metrics) {
        row.push_back(has && e->mean_metrics.count(m) ? CsvNumber(e->mean_metrics.at(m)) : "");
      }
    }
    rows.push_back(std::move(row));
  }
  std::string csv;
  for (const std::vector<std::string>& row : rows) {
    for (std::size_t i = 0; i < row.size(); ++i) {
      if (i > 0) csv.push_back(',');
      csv.append(CsvField(row[i]));
    }
    csv.push_back('\n');
  }
  return csv;
}

namespace {

void WriteSuccessPlot(const ResultsTable& t, const std::string& path) {
  BarChart chart;
  chart.title = "success (" + t.success + ") per task, 95% Wilson intervals";
  chart.y_label = "success rate";
  chart.groups = t.tasks;
  for (std::size_t c = 0; c < t.columns.size(); ++c) {
    BarSeries s;
    s.label = ColumnLabel(t.columns[c]);
    for (const std::string& task : t.tasks) {
      const TableEntry* e = Find(t, task, static_cast<int>(c));
      const bool has = e != nullptr && e->episodes > 0;
      s.values.push_back(has ? e->rate() : kNaN);
      s.lo.push_back(has ? e->ci.lo : kNaN);
      s.hi.push_back(has ? e->ci.hi : kNaN);
    }
    chart.series.push_back(std::move(s));
  }
  const int height = std::max(480, 80 + 22 * static_cast<int>(chart.series.size()));
  const int width = std::max(960, 160 * static_cast<int>(t.tasks.size()) + 260);
  WritePng(RenderBarChart(chart, width, height), path);
}

// Mean train_loss over the seeds' logs, step by step (the steps of the first log that has any).
LineSeries MeanLossCurve(const std::string& label, const std::vector<std::string>& logs) {
  LineSeries s;
  s.label = label;
  std::map<int64_t, std::pair<double, int>> by_step;
  std::vector<int64_t> steps;
  for (const std::string& path : logs) {
    for (const Json& line : ReadJsonLines(path)) {
      if (!line.has("step") || !line.has("train_loss") || line.at("train_loss").is_null()) continue;
      const int64_t step = line.at("step").as_int64();
      auto [it, inserted] = by_step.emplace(step, std::make_pair(0.0, 0));
      if (inserted) steps.push_back(step);
      it->second.first += line.at("train_loss").as_double();
      ++it->second.second;
    }
  }
  std::sort(steps.begin(), steps.end());
  for (int64_t step : steps) {
    const auto& [sum, n] = by_step.at(step);
    s.x.push_back(static_cast<double>(step));
    s.y.push_back(sum / n);
  }
  if (s.x.empty()) s.label += " (no log)";
  return s;
}

void WriteLossPlots(const std::string& dir, const ResultsTable& t, const std::vector<BenchEpisode>& episodes,
                    const std::vector<CellStatus>& cells) {
  // Training seeds of every (task, obs, policy), from the cell list or else the episodes.
  std::map<std::string, std::set<uint64_t>> seeds;
  auto key = [](const std::string& task, const std::string& obs, const std::string& policy) {
    return task + "/" + obs + "/" + policy;
  };
  for (const CellStatus& c : cells) seeds[key(c.task, c.obs, c.policy)].insert(c.train_seed);
  if (cells.empty()) {
    for (const BenchEpisode& e : episodes)
      seeds[key(e.record.task, e.record.obs, e.policy)].insert(e.train_seed);
  }
  std::vector<std::string> obs_modes;
  for (const auto& c : t.columns) {
    if (std::find(obs_modes.begin(), obs_modes.end(), c.second) == obs_modes.end())
      obs_modes.push_back(c.second);
  }
  for (const std::string& task : t.tasks) {
    for (const std::string& obs : obs_modes) {
      LinePlot plot;
      int with_logs = 0;
      std::size_t max_seeds = 0;
      for (const auto& col : t.columns) {
        if (col.second != obs) continue;
        const auto it = seeds.find(key(task, obs, col.first));
        if (it == seeds.end()) continue;
        std::vector<std::string> logs;
        for (uint64_t seed : it->second) {
          const std::string log =
              dir + "/cells/" + CellIdOf(task, obs, col.first, seed) + "/checkpoint/train_log.jsonl";
          if (FileExists(log)) logs.push_back(log);
        }
        max_seeds = std::max(max_seeds, logs.size());
        with_logs += logs.empty() ? 0 : 1;
        plot.series.push_back(MeanLossCurve(col.first, logs));
      }
      if (with_logs == 0) continue;
      bool positive = true;
      for (const LineSeries& s : plot.series) {
        for (double y : s.y) positive = positive && y > 0.0;
      }
      plot.log_y = positive;
      plot.title = "training loss, " + task + " (" + obs + "), mean over " + std::to_string(max_seeds) +
                   (max_seeds == 1 ? " seed" : " seeds");
      plot.x_label = "training step";
      plot.y_label = positive ? "train loss (log scale)" : "train loss";
      WritePng(RenderLinePlot(plot, 960, 480), dir + "/loss_" + task + "_" + obs + ".png");
    }
  }
}

struct TimingRow {
  int cells = 0;
  double train_s = 0.0, eval_s = 0.0, video_s = 0.0;
  double train_steps = 0.0;
  double ms_per_action_sum = 0.0;
  int ms_cells = 0;
};

std::string FormatTimingMarkdown(const Json& timing, const ReportHeader& h) {
  std::string md = "# Timing of suite `" + h.suite + "`\n\n";
  md +=
      "Wall-clock times measured on the machine that ran the cells (reported only; no result depends on "
      "them). Workers: " +
      std::to_string(timing.at("workers").as_int64()) +
      "; wall time of the last run: " + Duration(timing.at("wall_s").as_double()) +
      ". Cells kept from an earlier run (--resume) keep the times measured when they ran.\n\n";
  std::vector<std::pair<std::string, std::string>> order;
  std::map<std::pair<std::string, std::string>, TimingRow> rows;
  std::vector<std::string> tasks;
  std::map<std::pair<std::string, std::pair<std::string, std::string>>, std::pair<double, int>> per_task;
  double total_train = 0.0, total_eval = 0.0, total_video = 0.0;
  const Json& cells = timing.at("cells");
  for (std::size_t i = 0; i < cells.size(); ++i) {
    const Json& c = cells[i];
    if (c.at("status").as_string() == "pending") continue;
    const std::pair<std::string, std::string> col{c.at("policy").as_string(), c.at("obs").as_string()};
    if (!rows.count(col)) order.push_back(col);
    const std::string task = c.at("task").as_string();
    if (std::find(tasks.begin(), tasks.end(), task) == tasks.end()) tasks.push_back(task);
    TimingRow& r = rows[col];
    ++r.cells;
    r.train_s += c.at("train_s").as_double();
    r.eval_s += c.at("eval_s").as_double();
    r.video_s += c.at("video_s").as_double();
    r.train_steps += static_cast<double>(c.at("train_steps").as_int64());
    if (!c.at("ms_per_action").is_null()) {
      r.ms_per_action_sum += c.at("ms_per_action").as_double();
      ++r.ms_cells;
    }
    auto& pt = per_task[{task, col}];
    pt.first += c.at("train_s").as_double() + c.at("eval_s").as_double() + c.at("video_s").as_double();
    ++pt.second;
    total_train += c.at("train_s").as_double();
    total_eval += c.at("eval_s").as_double();
    total_video += c.at("video_s").as_double();
  }
  md +=
      "## Per policy\n\nMeans over the policy's finished cells. ms per action: the policy's Act() time, mean "
      "over evaluation episodes.\n\n"
      "| policy (obs) | cells | train steps | train time per cell | ms per train step | eval time per cell "
      "| ms per action |\n|---|---|---|---|---|---|---|\n";
  for (const auto& col : order) {
    const TimingRow& r = rows.at(col);
    const double n = r.cells;
    md += "| " + ColumnLabel(col) + " | " + std::to_string(r.cells) + " | " + Fixed(r.train_steps / n, 0) +
          " | " + Duration(r.train_s / n) + " | " +
          (r.train_steps > 0 ? Fixed(1e3 * r.train_s / r.train_steps, 2) : std::string("-")) + " | " +
          Duration(r.eval_s / n) + " | " +
          (r.ms_cells > 0 ? Fixed(r.ms_per_action_sum / r.ms_cells, 3) : std::string("-")) + " |\n";
  }
  md += "\n## Time per cell (training + evaluation + videos, mean over seeds)\n\n| task |";
  std::string rule = "|---|";
  for (const auto& col : order) {
    md += " " + ColumnLabel(col) + " |";
    rule += "---|";
  }
  md += "\n" + rule + "\n";
  for (const std::string& task : tasks) {
    md += "| " + task + " |";
    for (const auto& col : order) {
      const auto it = per_task.find({task, col});
      md += " " + (it == per_task.end() ? std::string("") : Duration(it->second.first / it->second.second)) +
            " |";
    }
    md += "\n";
  }
  double demos_total = 0.0;
  const Json& demos = timing.at("demos");
  if (demos.size() > 0) {
    md += "\n## Demonstrations\n\n| set | episodes | time |\n|---|---|---|\n";
    for (std::size_t i = 0; i < demos.size(); ++i) {
      const Json& d = demos[i];
      const double s = JsonNumberOrNaN(d.at("seconds"));
      if (std::isfinite(s)) demos_total += s;
      md += "| " + d.at("id").as_string() + " | " + std::to_string(d.at("episodes").as_int64()) + " | " +
            (std::isfinite(s) ? Duration(s) : std::string("-")) + " |\n";
    }
  }
  md += "\nTotal worker time: cells " + Duration(total_train + total_eval + total_video) + " (training " +
        Duration(total_train) + ", evaluation " + Duration(total_eval) + ", videos " + Duration(total_video) +
        "), demonstrations " + Duration(demos_total) + ".\n";
  return md;
}

}  // namespace

void WriteReport(const std::string& dir) {
  const std::string episodes_path = dir + "/episodes.jsonl";
  if (!FileExists(episodes_path)) {
    throw DataError({episodes_path, 0, 0},
                    "no episodes.jsonl: is this the output directory of `difftop bench`?");
  }
  const std::vector<BenchEpisode> episodes = ReadBenchEpisodes(episodes_path);
  const std::string cells_path = dir + "/cells.jsonl";
  const std::vector<CellStatus> cells =
      FileExists(cells_path) ? ReadCellStatuses(cells_path) : std::vector<CellStatus>{};
  ReportHeader header;
  header.suite = std::filesystem::path(dir).lexically_normal().filename().string();
  std::string success = "success_once";
  if (const std::string suite_path = dir + "/suite.yaml"; FileExists(suite_path)) {
    const SuiteConfig suite = LoadSuiteConfig(suite_path);
    header.suite = suite.name;
    header.description = suite.description;
    header.checkpoint = suite.checkpoint;
    success = suite.success;
  }
  const ResultsTable table = BuildResultsTable(episodes, cells, success);
  WriteFileAtomic(dir + "/table.md", FormatTableMarkdown(table, header));
  WriteFileAtomic(dir + "/table.csv", FormatTableCsv(table));
  if (const std::string timing_path = dir + "/timing.json"; FileExists(timing_path)) {
    const Json timing = ParseJson(ReadFile(timing_path), timing_path);
    try {
      WriteFileAtomic(dir + "/timing.md", FormatTimingMarkdown(timing, header));
    } catch (const std::invalid_argument& e) {
      throw DataError({timing_path, 0, 0}, std::string("not a timing file: ") + e.what());
    }
  }
  if (!table.tasks.empty() && !table.columns.empty()) WriteSuccessPlot(table, dir + "/success.png");
  WriteLossPlots(dir, table, episodes, cells);
}

}  // namespace difftop
