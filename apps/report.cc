#include "apps/report.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>
#include <stdexcept>

#include <boost/math/distributions/students_t.hpp>

#include "apps/curves.h"
#include "apps/reference_policies.h"
#include "apps/rl_report.h"
#include "core/atomic_file.h"
#include "core/errors.h"
#include "core/format.h"
#include "core/paths.h"
#include "perception/plot.h"

namespace difftop {
namespace {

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

std::string CsvNumber(double x) { return std::isfinite(x) ? FormatShortest(x) : ""; }

std::string CellIdOf(const std::string& task, const std::string& obs, const std::string& policy,
                     uint64_t seed) {
  return task + "/" + obs + "/" + policy + "/seed" + std::to_string(seed);
}

}  // namespace

Json BenchEpisodeToJson(const BenchEpisode& e) {
  const Json base = EpisodeToJson(e.record);
  Json j;
  j["task"] = e.record.task;
  j["obs"] = e.record.obs;
  j["policy"] = e.policy;
  j["policy_kind"] = e.policy_kind;
  j["train_seed"] = e.train_seed;
  for (auto it = base.begin(); it != base.end(); ++it) {
    const std::string& key = it.key();
    if (key == "task" || key == "obs" || key == "policy" || key == "ms_per_action") continue;
    j[key] = it.value();
  }
  return j;
}

BenchEpisode BenchEpisodeFromJson(const Json& j) {
  BenchEpisode e;
  e.policy = j.at("policy").get<std::string>();
  e.policy_kind = j.at("policy_kind").get<std::string>();
  e.train_seed = j.at("train_seed").get<uint64_t>();
  // The rest is an evaluation record (EpisodeToJson) whose policy is the kind, without the wall clock.
  Json record = j;
  record["policy"] = e.policy_kind;
  EraseKeys(&record, {"policy_kind", "train_seed"});
  record["ms_per_action"] = 0.0;
  e.record = EpisodeFromJson(record);
  return e;
}

std::vector<BenchEpisode> ReadBenchEpisodes(const std::string& path) {
  return ReadJsonLinesAs<BenchEpisode>(path, "a benchmark episode", BenchEpisodeFromJson);
}

Json CellStatusToJson(const CellStatus& s) {
  Json j;
  j["cell"] = s.cell;
  j["task"] = s.task;
  j["obs"] = s.obs;
  j["policy"] = s.policy;
  j["policy_kind"] = s.policy_kind;
  j["train_seed"] = s.train_seed;
  j["status"] = EnumName(s.status);
  j["error"] = StringOrNull(s.error);
  return j;
}

CellStatus CellStatusFromJson(const Json& j) {
  CellStatus s;
  s.cell = j.at("cell").get<std::string>();
  s.task = j.at("task").get<std::string>();
  s.obs = j.at("obs").get<std::string>();
  s.policy = j.at("policy").get<std::string>();
  s.policy_kind = j.at("policy_kind").get<std::string>();
  s.train_seed = j.at("train_seed").get<uint64_t>();
  const std::string status = j.at("status").get<std::string>();
  const std::optional<CellState> state = ParseEnum<CellState>(status);
  if (!state) {
    throw std::invalid_argument("status must be one of " + Join(EnumNames<CellState>()) + ", not \"" +
                                status + "\"");
  }
  s.status = *state;
  s.error = StringOrEmpty(j.at("error"));
  return s;
}

std::vector<CellStatus> ReadCellStatuses(const std::string& path) {
  return ReadJsonLinesAs<CellStatus>(path, "a cell status", CellStatusFromJson);
}

namespace {

// Rows (tasks) and columns (policy entry, obs) in order of first appearance, cells.jsonl first (it is in
// suite order), columns grouped by observation mode; and each column's policy kind.
void AddRowsAndColumns(const std::vector<BenchEpisode>& episodes, const std::vector<CellStatus>& cells,
                       ResultsTable* t) {
  std::vector<std::string> obs_order;
  std::vector<std::pair<std::string, std::string>> columns;
  auto see = [&](const std::string& task, const std::string& obs, const std::string& policy,
                 const std::string& kind) {
    if (std::find(t->tasks.begin(), t->tasks.end(), task) == t->tasks.end()) t->tasks.push_back(task);
    if (std::find(obs_order.begin(), obs_order.end(), obs) == obs_order.end()) obs_order.push_back(obs);
    const std::pair<std::string, std::string> col{policy, obs};
    if (std::find(columns.begin(), columns.end(), col) == columns.end()) columns.push_back(col);
    t->column_kinds[col] = kind;
  };
  for (const CellStatus& c : cells) see(c.task, c.obs, c.policy, c.policy_kind);
  for (const BenchEpisode& e : episodes) see(e.record.task, e.record.obs, e.policy, e.policy_kind);
  for (const std::string& obs : obs_order) {
    for (const auto& col : columns) {
      if (col.second == obs) t->columns.push_back(col);
    }
  }
}

int ColumnIndex(const ResultsTable& t, const std::string& policy, const std::string& obs) {
  const auto it = std::find(t.columns.begin(), t.columns.end(), std::make_pair(policy, obs));
  return static_cast<int>(it - t.columns.begin());
}

// What the episodes of each (task, column) entry add up to before the means are taken.
struct EntryTally {
  struct SeedCount {
    int n = 0, k = 0;
    std::vector<uint64_t> eval_seeds;
  };
  std::map<uint64_t, SeedCount> per_seed;
  std::map<std::string, std::vector<double>> metrics, max_metrics;  // finite values only
};

// Counts every episode into its entry (successes under `success`, per training seed, metrics).
std::map<std::pair<std::string, int>, EntryTally> TallyEpisodes(const std::vector<BenchEpisode>& episodes,
                                                                SuccessMetric success, ResultsTable* t) {
  std::map<std::pair<std::string, int>, EntryTally> tallies;
  std::map<std::string, std::set<std::string>> task_metrics;
  for (const BenchEpisode& e : episodes) {
    const std::pair<std::string, int> key{e.record.task, ColumnIndex(*t, e.policy, e.record.obs)};
    TableEntry& entry = t->entries[key];
    EntryTally& tally = tallies[key];
    const bool ok = IsSuccess(e.record, success);
    ++entry.episodes;
    entry.successes += ok ? 1 : 0;
    EntryTally::SeedCount& sc = tally.per_seed[e.train_seed];
    ++sc.n;
    sc.k += ok ? 1 : 0;
    sc.eval_seeds.push_back(e.record.seed);
    for (const auto& [name, v] : e.record.metrics) {
      task_metrics[e.record.task].insert(name);
      if (std::isfinite(v)) tally.metrics[name].push_back(v);
    }
    for (const auto& [name, v] : e.record.max_metrics) {
      if (std::isfinite(v)) tally.max_metrics[name].push_back(v);
    }
  }
  for (const auto& [task, names] : task_metrics) t->task_metrics[task] = {names.begin(), names.end()};
  return tallies;
}

// Cells per entry (from cells.jsonl, else the seeds seen in the episodes), failed and pending ones.
void CountCells(const std::vector<CellStatus>& cells,
                const std::map<std::pair<std::string, int>, EntryTally>& tallies, ResultsTable* t) {
  if (cells.empty()) {
    for (const auto& [key, tally] : tallies) t->entries[key].cells = static_cast<int>(tally.per_seed.size());
  }
  for (const CellStatus& c : cells) {
    TableEntry& entry = t->entries[{c.task, ColumnIndex(*t, c.policy, c.obs)}];
    ++entry.cells;
    ++t->planned_cells;
    if (c.status == CellState::kFailed) {
      ++entry.failed_cells;
      t->failures.push_back(c);
    } else if (c.status == CellState::kPending) {
      ++entry.pending_cells;
      ++t->pending_cells;
    }
  }
}

// The interval, the per-seed rates with their mean and sample standard deviation, the metric means.
void FinishEntry(const EntryTally& tally, TableEntry* entry) {
  entry->ci = WilsonInterval(entry->successes, entry->episodes);
  for (const auto& [seed, sc] : tally.per_seed) {
    entry->seed_rates.push_back(static_cast<double>(sc.k) / sc.n);
    entry->seeds.push_back(seed);
    entry->eval_seeds[seed] = sc.eval_seeds;
  }
  const SeedStats stats = MeanAndTInterval(entry->seed_rates);
  entry->seed_mean = stats.mean;
  entry->seed_std = stats.sd;
  entry->seed_ci = stats.ci;
  for (const auto& [name, v] : tally.metrics) entry->mean_metrics[name] = Mean(v);
  for (const auto& [name, v] : tally.max_metrics) entry->mean_max_metrics[name] = Mean(v);
}

}  // namespace

SeedStats MeanAndTInterval(const std::vector<double>& x) {
  SeedStats s;
  s.n = static_cast<int>(x.size());
  s.mean = s.sd = kNaN;
  s.ci = {kNaN, kNaN};
  if (x.empty()) return s;
  s.mean = Mean(x);
  if (x.size() < 2) return s;
  double ss = 0.0;
  for (double v : x) ss += (v - s.mean) * (v - s.mean);
  s.sd = std::sqrt(ss / static_cast<double>(x.size() - 1));
  const boost::math::students_t dist(static_cast<double>(x.size() - 1));
  const double half = boost::math::quantile(boost::math::complement(dist, 0.025)) * s.sd /
                      std::sqrt(static_cast<double>(x.size()));
  s.ci = {s.mean - half, s.mean + half};
  return s;
}

ResultsTable BuildResultsTable(const std::vector<BenchEpisode>& episodes,
                               const std::vector<CellStatus>& cells, SuccessMetric success) {
  ResultsTable t;
  t.success = success;
  AddRowsAndColumns(episodes, cells, &t);
  const std::map<std::pair<std::string, int>, EntryTally> tallies = TallyEpisodes(episodes, success, &t);
  CountCells(cells, tallies, &t);
  static const EntryTally kNone;
  for (auto& [key, entry] : t.entries) {
    const auto it = tallies.find(key);
    FinishEntry(it == tallies.end() ? kNone : it->second, &entry);
  }
  return t;
}

namespace {

// The per-seed rates of an entry by training seed; a reference row's single run stands for every seed.
struct SeedRates {
  bool reference = false;
  std::map<uint64_t, double> rate;
  std::map<uint64_t, std::vector<uint64_t>> eval_seeds;
};

std::optional<SeedRates> RatesOf(const ResultsTable& t, const std::string& task, const std::string& policy,
                                 const std::string& obs) {
  const int col = ColumnIndex(t, policy, obs);
  const auto it = t.entries.find({task, col});
  if (col >= static_cast<int>(t.columns.size()) || it == t.entries.end() || it->second.seeds.empty()) return {};
  SeedRates r;
  const auto kind = t.column_kinds.find({policy, obs});
  r.reference = kind != t.column_kinds.end() && IsReferenceKind(kind->second) && it->second.seeds.size() == 1;
  for (std::size_t i = 0; i < it->second.seeds.size(); ++i) r.rate[it->second.seeds[i]] = it->second.seed_rates[i];
  r.eval_seeds = it->second.eval_seeds;
  return r;
}

// d_k = rate_a(k) - rate_b(k) for every training seed both have on the same evaluation seeds.
PairedDifference PairOnTask(const SeedRates& a, const SeedRates& b) {
  PairedDifference d;
  const SeedRates& driver = a.reference && !b.reference ? b : a;
  std::vector<std::string> left_out;
  for (const auto& [seed, rate] : driver.rate) {
    const uint64_t sa = a.reference ? a.rate.begin()->first : seed, sb = b.reference ? b.rate.begin()->first : seed;
    if (!a.rate.count(sa) || !b.rate.count(sb)) {
      left_out.push_back("seed " + std::to_string(seed) + " missing");
      continue;
    }
    if (a.eval_seeds.at(sa) != b.eval_seeds.at(sb)) {
      left_out.push_back("seed " + std::to_string(seed) + " on other evaluation seeds");
      continue;
    }
    d.seeds.push_back(seed);
    d.diffs.push_back(a.rate.at(sa) - b.rate.at(sb));
  }
  d.note = Join(left_out, "; ");
  d.stats = MeanAndTInterval(d.diffs);
  return d;
}

// The average over tasks of their per-seed differences, on the seeds every task has.
PairedDifference AverageOverTasks(const std::vector<PairedDifference>& per_task) {
  PairedDifference avg;
  std::map<uint64_t, std::pair<double, int>> sums;
  for (const PairedDifference& d : per_task) {
    avg.tasks.push_back(d.task);
    for (std::size_t i = 0; i < d.seeds.size(); ++i) {
      sums[d.seeds[i]].first += d.diffs[i];
      ++sums[d.seeds[i]].second;
    }
  }
  std::vector<std::string> left_out;
  for (const auto& [seed, sum] : sums) {
    if (sum.second != static_cast<int>(per_task.size())) {
      left_out.push_back("seed " + std::to_string(seed) + " not on every task");
      continue;
    }
    avg.seeds.push_back(seed);
    avg.diffs.push_back(sum.first / sum.second);
  }
  avg.note = Join(left_out, "; ");
  avg.stats = MeanAndTInterval(avg.diffs);
  return avg;
}

}  // namespace

std::vector<PairedDifference> PairedDifferences(const ResultsTable& t, const std::vector<SuiteComparison>& comparisons) {
  std::vector<std::string> obs_modes;
  for (const auto& c : t.columns) {
    if (std::find(obs_modes.begin(), obs_modes.end(), c.second) == obs_modes.end()) obs_modes.push_back(c.second);
  }
  std::vector<PairedDifference> out;
  for (const SuiteComparison& c : comparisons) {
    for (const std::string& obs : obs_modes) {
      std::vector<PairedDifference> per_task;
      for (const std::string& task : t.tasks) {
        const std::optional<SeedRates> a = RatesOf(t, task, c.a, obs), b = RatesOf(t, task, c.b, obs);
        if (!a || !b) continue;
        PairedDifference d = PairOnTask(*a, *b);
        d.a = c.a;
        d.b = c.b;
        d.obs = obs;
        d.task = task;
        per_task.push_back(std::move(d));
      }
      out.insert(out.end(), per_task.begin(), per_task.end());
      if (per_task.size() < 2) continue;  // an average of one task is that task
      PairedDifference avg = AverageOverTasks(per_task);
      avg.a = c.a;
      avg.b = c.b;
      avg.obs = obs;
      out.push_back(std::move(avg));
    }
  }
  return out;
}

std::string ColumnLabel(const std::pair<std::string, std::string>& column) {
  return column.first + " (" + column.second + ")";
}

std::string FormatRate(const TableEntry& e) {
  return FormatFixed(e.rate(), 2) + " [" + FormatFixed(e.ci.lo, 2) + ", " + FormatFixed(e.ci.hi, 2) + "]";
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

// The headline text of an entry: the mean over training seeds of their success rates with the 95% t
// interval over seeds (clipped to [0, 1]); one seed: no interval, said; a reference row: one run.
std::string SeedText(const TableEntry* e, bool reference) {
  if (e == nullptr) return "";
  if (e->seed_rates.empty()) return EntryText(e);
  const std::size_t n = e->seed_rates.size();
  const int per_seed = static_cast<int>(std::lround(static_cast<double>(e->episodes) / n));
  std::string s = FormatFixed(e->seed_mean, 2);
  std::vector<std::string> notes;
  if (reference && n == 1) {
    notes.push_back("reference, 1 run x " + std::to_string(per_seed));
  } else if (n == 1) {
    notes.push_back("1 seed x " + std::to_string(per_seed) + ", no interval");
  } else {
    s += " [" + FormatFixed(std::max(0.0, e->seed_ci.lo), 2) + ", " + FormatFixed(std::min(1.0, e->seed_ci.hi), 2) +
         "]";
    notes.push_back(std::to_string(n) + " seeds x " + std::to_string(per_seed));
  }
  if (e->failed_cells > 0) notes.push_back(std::to_string(e->failed_cells) + "/" + std::to_string(e->cells) + " seeds failed");
  if (e->pending_cells > 0) {
    notes.push_back(std::to_string(e->pending_cells) + "/" + std::to_string(e->cells) + " seeds pending");
  }
  return s + " (" + Join(notes, ", ") + ")";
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

namespace {

std::string DefinitionText(SuccessMetric m) {
  return m == SuccessMetric::kSuccessOnce
             ? "`success_once`: the task's success condition held at some control step of the episode"
             : "`success_at_end`: the task's success condition held at the last control step of the episode";
}

bool IsReferenceColumn(const ResultsTable& t, std::size_t c) {
  const auto it = t.column_kinds.find(t.columns[c]);
  return it != t.column_kinds.end() && IsReferenceKind(it->second);
}

// The checkpoint rule in one line, above every table; the headline's names its validation column.
std::string RuleLine(const ResultsTable& t, bool headline = false) {
  std::string line = t.eval_split == EvalSplit::kTest
                         ? "Checkpoint: the last (test seeds; nothing is selected on test seeds)"
                         : "Checkpoint: the last (validation seeds: a tuning run, which never evaluates test seeds)";
  if (headline && !t.validation.empty()) {
    line += "; `validation`: the mean over seeds of each seed's last " + std::to_string(t.validation_last) +
            " in-training evaluations on validation seeds, reported beside it";
  }
  return line + ".\n\n";
}

// The validation column of an entry: "0.80 [0.55, 1.00] (3 seeds)"; "" without evaluations.
std::string ValidationText(const ResultsTable& t, const std::string& task, std::size_t c) {
  const auto it = t.validation.find({task, static_cast<int>(c)});
  if (it == t.validation.end() || it->second.stats.n == 0) return "";
  const SeedStats& st = it->second.stats;
  std::string s = FormatFixed(st.mean, 2);
  if (st.n >= 2) {
    s += " [" + FormatFixed(std::max(0.0, st.ci.lo), 2) + ", " + FormatFixed(std::min(1.0, st.ci.hi), 2) + "] (" +
         std::to_string(st.n) + " seeds)";
  } else {
    s += " (1 seed)";
  }
  return s;
}

// Whether column c has a validation column (some task has in-training evaluations for it).
bool HasValidation(const ResultsTable& t, std::size_t c) {
  for (const auto& [key, v] : t.validation) {
    if (key.second == static_cast<int>(c)) return true;
  }
  return false;
}

// The headline's header: every column, each followed by its validation column when it has one.
std::string HeadlineHeaderRow(const ResultsTable& t) {
  std::string s = "| task |", rule = "|---|";
  for (std::size_t c = 0; c < t.columns.size(); ++c) {
    s += " " + ColumnLabel(t.columns[c]) + " |";
    rule += "---|";
    if (HasValidation(t, c)) {
      s += " validation, last " + std::to_string(t.validation_last) + " |";
      rule += "---|";
    }
  }
  return s + "\n" + rule + "\n";
}

// "## Success (`<definition>`) ..." : the headline table of one success definition.
std::string SeedMeanSection(const ResultsTable& t) {
  std::string md = "\n## Success (`" + std::string(EnumName(t.success)) +
                   "`), mean over training seeds\n\nMean of the per-seed success rates [95% Student-t interval over "
                   "seeds, clipped to [0, 1]] (seeds x evaluation episodes each). " +
                   RuleLine(t, true) + HeadlineHeaderRow(t);
  for (const std::string& task : t.tasks) {
    md += "| " + task + " |";
    for (std::size_t c = 0; c < t.columns.size(); ++c) {
      md += " " + SeedText(Find(t, task, static_cast<int>(c)), IsReferenceColumn(t, c)) + " |";
      if (HasValidation(t, c)) md += " " + ValidationText(t, task, c) + " |";
    }
    md += "\n";
  }
  return md;
}

std::string SignedFixed(double x) { return (x >= 0.0 ? "+" : "") + FormatFixed(x, 2); }

// `headline`: the table's own success definition ("## Paired differences"); otherwise the section is
// the other definition's, headed "## Paired differences (`<definition>`)".
std::string PairedDifferencesSection(const ResultsTable& t, const std::vector<SuiteComparison>& comparisons,
                                     bool headline) {
  const std::vector<PairedDifference> diffs = PairedDifferences(t, comparisons);
  const std::string definition = EnumName(t.success);
  std::string md = "\n## Paired differences" + (headline ? std::string() : " (`" + definition + "`)") +
                   "\n\nSuccess (`" + definition +
                   "`) of a minus b per training seed (the same seed index and the same evaluation seeds), mean "
                   "[95% Student-t interval over seeds]; the average over tasks takes each seed's mean difference "
                   "over the tasks. A reference row is one run, paired with every seed.\n\n"
                   "| a - b | obs | task | difference | seeds | note |\n|---|---|---|---|---|---|\n";
  if (diffs.empty()) md += "| (no comparison has both entries in the table) | | | | | |\n";
  for (const PairedDifference& d : diffs) {
    std::string value = "-";
    if (d.stats.n >= 2) {
      value = SignedFixed(d.stats.mean) + " [" + SignedFixed(d.stats.ci.lo) + ", " + SignedFixed(d.stats.ci.hi) + "]";
    } else if (d.stats.n == 1) {
      value = SignedFixed(d.stats.mean) + " (1 seed, no interval)";
    }
    md += "| " + d.a + " - " + d.b + " | " + d.obs + " | " +
          (d.task.empty() ? "**mean over " + std::to_string(d.tasks.size()) + " tasks**" : d.task) + " | " + value +
          " | " + std::to_string(d.stats.n) + " | " + OneLine(d.note) + " |\n";
  }
  return md;
}

}  // namespace

std::string FormatTableMarkdown(const ResultsTable& t, const ReportHeader& h, const ResultsTable* other) {
  std::string md = "# Results of suite `" + (h.suite.empty() ? std::string("?") : h.suite) + "`\n\n";
  if (!h.description.empty()) md += OneLine(h.description, 2000) + "\n\n";
  md += "- Success: " + DefinitionText(t.success) + " (the headline).";
  if (other != nullptr) md += " Also reported: " + DefinitionText(other->success) + ".";
  md += "\n- Checkpoint: `" + std::string(EnumName(h.checkpoint)) +
        "` (the weights at the end of training; no checkpoint selection on evaluation episodes).";
  if (!t.validation.empty()) {
    md += " Beside each headline entry, `validation, last " + std::to_string(t.validation_last) +
          "`: the mean over training seeds of each seed's mean success over its last " +
          std::to_string(t.validation_last) +
          " evaluations during training on validation seeds (the last of them evaluates the same final "
          "weights); reported, never used to select (learning curves: curves/).";
  }
  md += "\n";
  md += h.eval_split == EvalSplit::kTest
            ? "- Evaluation seeds: the tasks' test range (`eval` split), disjoint from the demonstration and "
              "validation seeds (docs/protocol.md).\n"
            : "- Evaluation seeds: the tasks' **validation** range (a tuning run, not a result to report; "
              "docs/protocol.md).\n";
  md +=
      "- Headline: the mean over training seeds of each seed's success rate, with a 95% Student-t interval over "
      "seeds (none with one seed). The pooled table below counts every episode of every seed as independent "
      "(95% Wilson interval), which understates the spread between seeds.\n";
  if (t.pending_cells > 0) {
    md += "- **Partial**: " + std::to_string(t.planned_cells - t.pending_cells) + " of " +
          std::to_string(t.planned_cells) + " cells finished.\n";
  }
  md += SeedMeanSection(t);
  if (other != nullptr) md += SeedMeanSection(*other);
  md += "\n## Pooled episodes (`" + std::string(EnumName(t.success)) +
        "`)\n\nSuccess rate over every evaluation episode of every training seed [95% Wilson interval over the "
        "pooled episodes]. " +
        RuleLine(t) +
        HeaderRow(t, {"task"});
  for (const std::string& task : t.tasks) {
    md += "| " + task + " |";
    for (std::size_t c = 0; c < t.columns.size(); ++c) md += " " + EntryText(Find(t, task, c)) + " |";
    md += "\n";
  }
  bool any_metric = false;
  for (const auto& [task, names] : t.task_metrics) any_metric = any_metric || !names.empty();
  if (any_metric) {
    md +=
        "\n## Task metrics\n\nMean over episodes of each metric at the end of the episode (and of its "
        "maximum "
        "over the episode). " +
        RuleLine(t) +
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
            text = FormatFixed(e->mean_metrics.at(m), 3);
            if (e->mean_max_metrics.count(m))
              text += " (max " + FormatFixed(e->mean_max_metrics.at(m), 3) + ")";
          } else if (e != nullptr) {
            text = "-";
          }
          md += " " + text + " |";
        }
        md += "\n";
      }
    }
  }
  if (!h.comparisons.empty()) {
    md += PairedDifferencesSection(t, h.comparisons, /*headline=*/true);
    // The same comparisons under the other success definition (e.g. a policy that opens the drawer and
    // pulls it back succeeds once but not at the end).
    if (other != nullptr) md += PairedDifferencesSection(*other, h.comparisons, /*headline=*/false);
  }
  if (!t.failures.empty()) {
    md += "\n## Failed cells\n\n";
    for (const CellStatus& f : t.failures) md += "- `" + f.cell + "`: " + OneLine(f.error) + "\n";
  }
  return md;
}

std::string FormatTableCsv(const ResultsTable& t, const ResultsTable* other) {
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
    for (const char* f : {" success", " ci_lo", " ci_hi", " episodes", " failed_seeds", " seed_mean", " seed_t_lo",
                          " seed_t_hi", " seeds"})
      header.push_back(l + f);
    if (!t.validation.empty()) {
      for (const char* f : {" val_last_mean", " val_last_t_lo", " val_last_t_hi", " val_last_seeds"})
        header.push_back(l + f);
    }
    if (other != nullptr) {
      for (const char* f : {" seed_mean", " seed_t_lo", " seed_t_hi"})
        header.push_back(l + " " + EnumName(other->success) + f);
    }
    for (const std::string& m : all_metrics) header.push_back(l + " " + m);
    for (const std::string& m : all_metrics) header.push_back(l + " max_" + m);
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
      auto seed_fields = [&](const TableEntry* x) {
        const bool any = x != nullptr && !x->seed_rates.empty();
        row.push_back(any ? CsvNumber(x->seed_mean) : "");
        row.push_back(any ? CsvNumber(x->seed_ci.lo) : "");
        row.push_back(any ? CsvNumber(x->seed_ci.hi) : "");
      };
      seed_fields(e);
      row.push_back(e != nullptr ? std::to_string(e->seed_rates.size()) : "");
      if (!t.validation.empty()) {
        const auto v = t.validation.find({task, static_cast<int>(c)});
        const bool any = v != t.validation.end() && v->second.stats.n > 0;
        row.push_back(any ? CsvNumber(v->second.stats.mean) : "");
        row.push_back(any ? CsvNumber(v->second.stats.ci.lo) : "");
        row.push_back(any ? CsvNumber(v->second.stats.ci.hi) : "");
        row.push_back(any ? std::to_string(v->second.stats.n) : "");
      }
      if (other != nullptr) seed_fields(Find(*other, task, static_cast<int>(c)));
      for (const std::string& m : all_metrics) {
        row.push_back(has && e->mean_metrics.count(m) ? CsvNumber(e->mean_metrics.at(m)) : "");
      }
      for (const std::string& m : all_metrics) {
        row.push_back(has && e->mean_max_metrics.count(m) ? CsvNumber(e->mean_max_metrics.at(m)) : "");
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
  chart.title = "success (" + std::string(EnumName(t.success)) + ") per task, 95% Wilson intervals";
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
      if (!line.contains("step") || !line.contains("train_loss") || line.at("train_loss").is_null()) continue;
      const int64_t step = line.at("step").get<int64_t>();
      auto [it, inserted] = by_step.emplace(step, std::make_pair(0.0, 0));
      if (inserted) steps.push_back(step);
      it->second.first += line.at("train_loss").get<double>();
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
        const auto kind = t.column_kinds.find(col);
        if (kind != t.column_kinds.end() && IsReferenceKind(kind->second)) continue;  // not trained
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

// The cells of cells.jsonl, or else those the episodes name (with a kind: reference rows are skipped).
std::vector<CellStatus> CellsOrEpisodeCells(const std::vector<CellStatus>& cells,
                                            const std::vector<BenchEpisode>& episodes) {
  if (!cells.empty()) return cells;
  std::vector<CellStatus> out;
  std::set<std::string> seen;
  for (const BenchEpisode& e : episodes) {
    const std::string id = CellIdOf(e.record.task, e.record.obs, e.policy, e.train_seed);
    if (!seen.insert(id).second) continue;
    out.push_back({id, e.record.task, e.record.obs, e.policy, e.policy_kind, e.train_seed, CellState::kOk, ""});
  }
  return out;
}

// The validation column of every (task, column) with in-training evaluations (apps/curves.h).
void AddValidationColumn(const std::vector<CellCurve>& curves, int last, ResultsTable* t) {
  const std::map<EntryKey, ValidationColumn> v = ValidationLastMeans(curves, last, t->success);
  t->validation_last = last;
  for (const std::string& task : t->tasks) {
    for (std::size_t c = 0; c < t->columns.size(); ++c) {
      const auto it = v.find({task, t->columns[c].second, t->columns[c].first});
      if (it != v.end()) t->validation[{task, static_cast<int>(c)}] = it->second;
    }
  }
}

// curves/curves.csv and the PNGs (apps/curves.h), when any cell evaluated during training.
void WriteCurves(const std::string& dir, const std::vector<CellCurve>& curves, SuccessMetric success) {
  bool any = false;
  for (const CellCurve& c : curves) any = any || !c.points.empty();
  if (!any) return;
  MakeDirs(dir + "/curves");
  WriteFileAtomic(dir + "/curves/curves.csv", FormatCurvesCsv(curves));
  WriteCurvePlots(dir + "/curves", curves, success);
}

// The finished cells of timing.json summed per column (policy entry, obs) and per (task, column).
struct TimingTally {
  struct Column {
    int cells = 0;
    double train_s = 0.0, eval_s = 0.0, video_s = 0.0;
    double train_steps = 0.0;
    double ms_per_action_sum = 0.0;
    int ms_cells = 0;
  };
  using Key = std::pair<std::string, std::string>;
  std::vector<Key> order;  // columns in order of first appearance
  std::map<Key, Column> columns;
  std::vector<std::string> tasks;
  std::map<std::pair<std::string, Key>, std::pair<double, int>> per_task;  // (sum of cell times, cells)
  double total_train = 0.0, total_eval = 0.0, total_video = 0.0;
};

TimingTally TallyTiming(const Json& timing) {
  TimingTally tally;
  for (const Json& c : timing.at("cells")) {
    if (c.at("status").get<std::string>() == EnumName(CellState::kPending)) continue;
    const TimingTally::Key col{c.at("policy").get<std::string>(), c.at("obs").get<std::string>()};
    if (!tally.columns.count(col)) tally.order.push_back(col);
    const std::string task = c.at("task").get<std::string>();
    if (std::find(tally.tasks.begin(), tally.tasks.end(), task) == tally.tasks.end())
      tally.tasks.push_back(task);
    const double train_s = c.at("train_s").get<double>(), eval_s = c.at("eval_s").get<double>(),
                 video_s = c.at("video_s").get<double>();
    TimingTally::Column& r = tally.columns[col];
    ++r.cells;
    r.train_s += train_s;
    r.eval_s += eval_s;
    r.video_s += video_s;
    r.train_steps += static_cast<double>(c.at("train_steps").get<int64_t>());
    if (!c.at("ms_per_action").is_null()) {
      r.ms_per_action_sum += c.at("ms_per_action").get<double>();
      ++r.ms_cells;
    }
    auto& pt = tally.per_task[{task, col}];
    pt.first += train_s + eval_s + video_s;
    ++pt.second;
    tally.total_train += train_s;
    tally.total_eval += eval_s;
    tally.total_video += video_s;
  }
  return tally;
}

std::string PerPolicyTimingTable(const TimingTally& tally) {
  std::string md =
      "## Per policy\n\nMeans over the policy's finished cells. ms per action: the policy's Act() time, mean "
      "over evaluation episodes.\n\n"
      "| policy (obs) | cells | train steps | train time per cell | ms per train step | eval time per cell "
      "| ms per action |\n|---|---|---|---|---|---|---|\n";
  for (const auto& col : tally.order) {
    const TimingTally::Column& r = tally.columns.at(col);
    const double n = r.cells;
    md += "| " + ColumnLabel(col) + " | " + std::to_string(r.cells) + " | " +
          FormatFixed(r.train_steps / n, 0) + " | " + FormatSeconds(r.train_s / n) + " | " +
          (r.train_steps > 0 ? FormatFixed(1e3 * r.train_s / r.train_steps, 2) : std::string("-")) + " | " +
          FormatSeconds(r.eval_s / n) + " | " +
          (r.ms_cells > 0 ? FormatFixed(r.ms_per_action_sum / r.ms_cells, 3) : std::string("-")) + " |\n";
  }
  return md;
}

std::string PerTaskTimingTable(const TimingTally& tally) {
  std::string md = "## Time per cell (training + evaluation + videos, mean over seeds)\n\n| task |";
  std::string rule = "|---|";
  for (const auto& col : tally.order) {
    md += " " + ColumnLabel(col) + " |";
    rule += "---|";
  }
  md += "\n" + rule + "\n";
  for (const std::string& task : tally.tasks) {
    md += "| " + task + " |";
    for (const auto& col : tally.order) {
      const auto it = tally.per_task.find({task, col});
      md += " " +
            (it == tally.per_task.end() ? std::string("")
                                        : FormatSeconds(it->second.first / it->second.second)) +
            " |";
    }
    md += "\n";
  }
  return md;
}

// The demonstration sets' table ("" without any) and, in *total, their summed time.
std::string DemosTimingTable(const Json& demos, double* total) {
  *total = 0.0;
  if (demos.empty()) return "";
  std::string md = "\n## Demonstrations\n\n| set | episodes | time |\n|---|---|---|\n";
  for (const Json& d : demos) {
    const double s = NumberOrNaN(d.at("seconds"));
    if (std::isfinite(s)) *total += s;
    md += "| " + d.at("id").get<std::string>() + " | " + std::to_string(d.at("episodes").get<int64_t>()) +
          " | " + (std::isfinite(s) ? FormatSeconds(s) : std::string("-")) + " |\n";
  }
  return md;
}

std::string FormatTimingMarkdown(const Json& timing, const ReportHeader& h) {
  const TimingTally tally = TallyTiming(timing);
  double demos_total = 0.0;
  const std::string demos = DemosTimingTable(timing.at("demos"), &demos_total);
  return "# Timing of suite `" + h.suite + "`\n\n" +
         "Wall-clock times measured on the machine that ran the cells (reported only; no result depends on "
         "them). Workers: " +
         std::to_string(timing.at("workers").get<int64_t>()) +
         (timing.contains("threads") ? " x " + std::to_string(timing.at("threads").get<int64_t>()) + " threads" : "") +
         "; wall time of the last run: " + FormatSeconds(timing.at("wall_s").get<double>()) +
         ". Cells kept from an earlier run (--resume) keep the times measured when they ran.\n\n" +
         PerPolicyTimingTable(tally) + "\n" + PerTaskTimingTable(tally) + demos +
         "\nTotal worker time: cells " +
         FormatSeconds(tally.total_train + tally.total_eval + tally.total_video) + " (training " +
         FormatSeconds(tally.total_train) + ", evaluation " + FormatSeconds(tally.total_eval) + ", videos " +
         FormatSeconds(tally.total_video) + "), demonstrations " + FormatSeconds(demos_total) + ".\n";
}

// timing.md from timing.json, when there is one.
void WriteTimingReport(const std::string& dir, const ReportHeader& header) {
  const std::string timing_path = dir + "/timing.json";
  if (!FileExists(timing_path)) return;
  const Json timing = ReadJsonFile(timing_path);
  std::string md;
  try {
    md = FormatTimingMarkdown(timing, header);
  } catch (const nlohmann::json::exception& e) {
    throw DataError({timing_path}, "not a timing file: " + JsonErrorMessage(e));
  }
  WriteFileAtomic(dir + "/timing.md", md);
}

}  // namespace

void WriteReport(const std::string& dir) {
  const std::string episodes_path = dir + "/episodes.jsonl";
  if (!FileExists(episodes_path)) {
    throw DataError({episodes_path}, "no episodes.jsonl: is this the output directory of `difftop bench`?");
  }
  const std::vector<BenchEpisode> episodes = ReadBenchEpisodes(episodes_path);
  const std::string cells_path = dir + "/cells.jsonl";
  const std::vector<CellStatus> cells =
      FileExists(cells_path) ? ReadCellStatuses(cells_path) : std::vector<CellStatus>{};
  ReportHeader header;
  header.suite = std::filesystem::path(dir).lexically_normal().filename().string();
  SuccessMetric success = SuccessMetric::kSuccessOnce;
  if (const std::string suite_path = dir + "/suite.yaml"; FileExists(suite_path)) {
    const SuiteConfig suite = LoadSuiteConfig(suite_path);
    header.suite = suite.name;
    header.description = suite.description;
    header.checkpoint = suite.checkpoint;
    header.eval_split = suite.eval_split;
    header.comparisons = suite.comparisons;
    header.validation_mean_last = suite.validation_mean_last;
    success = suite.success;
    if (suite.is_rl()) {  // an RL suite: its own tables and curves (apps/rl_report.h)
      WriteRlReport(dir, suite);
      WriteTimingReport(dir, header);
      return;
    }
  }
  const SuccessMetric other_success =
      success == SuccessMetric::kSuccessOnce ? SuccessMetric::kSuccessAtEnd : SuccessMetric::kSuccessOnce;
  const std::vector<CellCurve> curves = ReadCurves(dir, CellsOrEpisodeCells(cells, episodes));
  ResultsTable table = BuildResultsTable(episodes, cells, success);
  ResultsTable other = BuildResultsTable(episodes, cells, other_success);
  AddValidationColumn(curves, header.validation_mean_last, &table);
  AddValidationColumn(curves, header.validation_mean_last, &other);
  table.eval_split = other.eval_split = header.eval_split;
  WriteFileAtomic(dir + "/table.md", FormatTableMarkdown(table, header, &other));
  WriteFileAtomic(dir + "/table.csv", FormatTableCsv(table, &other));
  WriteTimingReport(dir, header);
  if (!table.tasks.empty() && !table.columns.empty()) WriteSuccessPlot(table, dir + "/success.png");
  WriteLossPlots(dir, table, episodes, cells);
  WriteCurves(dir, curves, success);
}

}  // namespace difftop
