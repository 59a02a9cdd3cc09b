#include "apps/runner.h"

#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <stdexcept>

#include "apps/policies.h"
#include "apps/process_pool.h"
#include "apps/reference_policies.h"
#include "apps/rl_cell.h"
#include "core/atomic_file.h"
#include "learning/policy_checkpoint.h"
#include "rl/online_loop.h"
#include "core/demo_file.h"
#include "core/errors.h"
#include "core/format.h"
#include "core/paths.h"
#include "core/yaml_io.h"
#include "tasks/demos.h"
#include "tasks/registry.h"

namespace difftop {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// "n things" / "1 thing".
std::string Count(std::size_t n, const std::string& one, const std::string& many) {
  return std::to_string(n) + " " + (n == 1 ? one : many);
}

// The result of a cell before (or without) running it: its labels, status failed.
CellResult ResultOf(const CellSpec& c) {
  CellResult r;
  r.id = c.id;
  r.fingerprint = c.fingerprint;
  r.task = c.task;
  r.obs = c.obs;
  r.policy = c.policy;
  r.policy_kind = c.policy_kind;
  r.train_seed = c.train_seed;
  r.base = c.base;
  r.status = CellState::kFailed;
  return r;
}

void WriteResult(const std::string& path, const CellResult& r) { WriteCellResult(path, r); }

std::string CellLine(const CellResult& r, SuccessMetric success) {
  if (!r.ok()) return "FAILED: " + FirstLine(r.error);
  int k = 0;
  double ret = 0.0;
  bool has_return = !r.episodes.empty();
  for (const EpisodeRecord& e : r.episodes) {
    k += IsSuccess(e, success) ? 1 : 0;
    const auto it = e.metrics.find("return");
    has_return = has_return && it != e.metrics.end();
    if (it != e.metrics.end()) ret += it->second;
  }
  const std::string rate = "success " + FormatSuccess(k, static_cast<int64_t>(r.episodes.size()));
  // An RL cell's episodes carry their return (apps/rl_cell.h).
  if (!has_return) return rate;
  return "test return " + FormatFixed(ret / static_cast<double>(r.episodes.size()), 2) + ", " + rate;
}

double MeanMsPerAction(const CellResult& r) {
  double sum = 0.0;
  int n = 0;
  for (const EpisodeRecord& e : r.episodes) {
    if (e.steps > 0) {
      sum += e.ms_per_action;
      ++n;
    }
  }
  return n ? sum / n : kNaN;
}

// Episode JSON without its wall-clock field, for comparing two evaluations of the same episodes.
std::string DeterministicText(const EpisodeRecord& r) {
  Json j = EpisodeToJson(r);
  EraseKeys(&j, {"ms_per_action"});
  return DumpJson(j);
}

// ---- The assembled files: episodes.jsonl, cells.jsonl, timing.json (then the report).

std::string EpisodesJsonl(const SuitePlan& plan, const std::vector<std::optional<CellResult>>& results) {
  std::string text;
  for (std::size_t i = 0; i < plan.cells.size(); ++i) {
    if (!results[i]) continue;
    const CellSpec& c = plan.cells[i];
    for (const EpisodeRecord& e : results[i]->episodes) {
      text += DumpJson(BenchEpisodeToJson({c.policy, c.policy_kind, c.train_seed, e})) + "\n";
    }
  }
  return text;
}

std::string CellsJsonl(const SuitePlan& plan, const std::vector<std::optional<CellResult>>& results) {
  std::string text;
  for (std::size_t i = 0; i < plan.cells.size(); ++i) {
    const CellSpec& c = plan.cells[i];
    const std::optional<CellResult>& r = results[i];
    const CellStatus status{c.id,
                            c.task,
                            c.obs,
                            c.policy,
                            c.policy_kind,
                            c.train_seed,
                            r ? r->status : CellState::kPending,
                            r ? r->error : ""};
    text += DumpJson(CellStatusToJson(status)) + "\n";
  }
  return text;
}

Json CellTiming(const CellSpec& c, const std::optional<CellResult>& r) {
  Json t;
  t["cell"] = c.id;
  t["task"] = c.task;
  t["obs"] = c.obs;
  t["policy"] = c.policy;
  t["policy_kind"] = c.policy_kind;
  t["train_seed"] = c.train_seed;
  if (!r) {
    t["status"] = EnumName(CellState::kPending);
    return t;
  }
  t["status"] = EnumName(r->status);
  t["train_steps"] = r->train.steps;
  t["train_s"] = r->train_s;
  t["validation_eval_s"] = r->train.eval_seconds;  // of train_s: the evaluations during training
  t["eval_s"] = r->eval_s;
  t["video_s"] = r->video_s;
  t["total_s"] = r->total_s;
  t["eval_episodes"] = static_cast<int64_t>(r->episodes.size());
  t["ms_per_action"] = MeanMsPerAction(*r);
  return t;
}

Json TimingJson(const SuitePlan& plan, const std::vector<std::optional<CellResult>>& results,
                const std::vector<double>& demos_seconds, int workers, int threads, double wall_s) {
  Json timing;
  timing["suite"] = plan.suite.name;
  timing["workers"] = workers;
  timing["threads"] = threads;
  timing["wall_s"] = wall_s;
  timing["cells"] = Json::array();
  for (std::size_t i = 0; i < plan.cells.size(); ++i)
    timing["cells"].push_back(CellTiming(plan.cells[i], results[i]));
  timing["demos"] = Json::array();
  for (std::size_t d = 0; d < plan.demos.size(); ++d) {
    Json demos;
    demos["id"] = plan.demos[d].id;
    demos["episodes"] = plan.demos[d].episodes;
    demos["seconds"] = demos_seconds[d];
    timing["demos"].push_back(std::move(demos));
  }
  return timing;
}

void WriteOutputs(const SuitePlan& plan, const std::string& out,
                  const std::vector<std::optional<CellResult>>& results,
                  const std::vector<double>& demos_seconds, int workers, int threads, double wall_s) {
  WriteFileAtomic(out + "/episodes.jsonl", EpisodesJsonl(plan, results));
  WriteFileAtomic(out + "/cells.jsonl", CellsJsonl(plan, results));
  WriteFileAtomic(out + "/timing.json",
                  DumpJson(TimingJson(plan, results, demos_seconds, workers, threads, wall_s)) + "\n");
  WriteReport(out);
}

// ---- One run of a suite (RunBench).

// The state of a `difftop bench` run: every cell's result, every demonstration set's state and the
// worker processes. Run() goes through the steps in order: load the earlier results (--resume), decide
// which demonstrations must be recorded, then keep up to `workers` jobs running, recording every cell as
// its job ends, until every cell is recorded.
class BenchRun {
 public:
  BenchRun(const SuitePlan& plan, const RunnerOptions& options);
  BenchSummary Run();

 private:
  enum class DemosState { kUnneeded, kNeeded, kRunning, kReady, kFailed };
  // A job running in a worker process: a demonstration set or a cell.
  struct Job {
    bool is_cell = false;
    std::size_t index = 0;  // into plan.demos or plan.cells
    std::string log;
  };

  void LoadEarlierResults();
  void RedoBasesWithoutCheckpoints();
  void PlanDemos();
  void PrintStart() const;
  std::vector<std::size_t> LaunchOrder() const;
  bool StartNextJob();
  void StartDemos(std::size_t d);
  bool StartCellOrRecordUnrun(std::size_t i);
  void StartCell(std::size_t i);
  bool RetryAfterSignal(const Job& job, const ProcessPool::Exit& exit);
  bool DemosReusable(std::size_t d) const;
  void OnExit(const ProcessPool::Exit& exit);
  void OnDemosExit(const Job& job, const ProcessPool::Exit& exit);
  void OnCellExit(const Job& job, const ProcessPool::Exit& exit);
  void Record(std::size_t i, CellResult r, double seconds, bool spawned);
  void RecordUnrun(std::size_t i, const std::string& error);
  void WriteOutputsNow() const;
  BenchSummary Summary() const;

  const SuitePlan& plan_;
  const RunnerOptions& options_;
  const std::string out_;
  const std::size_t n_cells_;
  Clock::time_point start_;
  std::string exe_;
  std::map<std::string, std::size_t> cell_index_;
  std::vector<std::optional<CellResult>> results_;
  std::vector<bool> started_;
  std::vector<std::vector<std::string>> cell_retries_, demos_retries_;  // why earlier attempts were retried
  int existing_ = 0;  // cells with a result.json before this run
  int reused_ = 0;    // of those, kept
  std::map<std::string, std::size_t> demos_index_;
  std::vector<DemosState> demos_state_;
  std::vector<std::string> demos_error_;
  std::vector<double> demos_seconds_;
  std::vector<std::size_t> launch_order_;
  ProcessPool pool_;
  std::map<pid_t, Job> jobs_;
  int finished_ = 0;      // cells recorded, kept ones included
  int recorded_now_ = 0;  // cells recorded in this run
  int ran_ = 0;           // cells that ran in a worker in this run, and their time
  double ran_seconds_ = 0.0;
};

BenchRun::BenchRun(const SuitePlan& plan, const RunnerOptions& options)
    : plan_(plan),
      options_(options),
      out_(options.out_dir),
      n_cells_(plan.cells.size()),
      start_(Clock::now()) {
  if (options.workers < 1) throw ConfigError({"--workers"}, "must be >= 1 (worker processes)");
  if (options.threads < 1 || options.threads > 64) {
    throw ConfigError({"--threads"}, "must be in [1, 64] (compute threads per worker)");
  }
  if (options.out_dir.empty()) throw ConfigError({"--out"}, "the output directory is empty");
  exe_ = options.executable.empty() ? SelfExecutable() : options.executable;
  if (::access(exe_.c_str(), X_OK) != 0) {
    throw ConfigError({exe_}, "the worker executable is missing or not executable (it runs `bench-cell`)");
  }
  results_.resize(n_cells_);
  started_.assign(n_cells_, false);
  cell_retries_.resize(n_cells_);
  demos_retries_.resize(plan.demos.size());
  for (std::size_t i = 0; i < n_cells_; ++i) cell_index_[plan.cells[i].id] = i;
}

BenchSummary BenchRun::Run() {
  const DirectoryLock lock(out_, "difftop bench --suite " + plan_.suite.name + " --out " + out_);
  MakeDirs(out_ + "/cells");
  MakeDirs(out_ + "/demos");
  LoadEarlierResults();
  RedoBasesWithoutCheckpoints();
  if (!options_.resume && existing_ > 0) {
    throw ConfigError({out_}, "the output directory already holds the results of " +
                                  std::to_string(existing_) +
                                  " cells: pass --resume to keep the finished ones (cells whose inputs "
                                  "changed are redone), or choose another --out");
  }
  WriteFileAtomic(out_ + "/suite.yaml", ResolvedSuiteText(plan_));
  PlanDemos();
  PrintStart();
  launch_order_ = LaunchOrder();
  finished_ = reused_;
  while (true) {
    while (pool_.running() < options_.workers && StartNextJob()) {
    }
    if (pool_.running() == 0) break;  // nothing runs and nothing can start: done
    OnExit(pool_.WaitAny());
  }
  for (std::size_t i = 0; i < n_cells_; ++i) {
    DIFFTOP_CHECK_MSG(results_[i].has_value(), "bench: cell " + plan_.cells[i].id + " was never scheduled");
  }
  WriteOutputsNow();
  return Summary();
}

// --resume: a cell whose result.json carries its current fingerprint is kept (unreadable ones, e.g.
// written by another version, are redone), unless its worker was killed by a signal (an OOM kill, a
// crash): that cell runs again. Without --resume, existing results only count (Run refuses
// to overwrite them).
void BenchRun::LoadEarlierResults() {
  for (std::size_t i = 0; i < n_cells_; ++i) {
    const CellSpec& c = plan_.cells[i];
    const std::string path = CellDir(out_, c.id) + "/result.json";
    if (!FileExists(path)) continue;
    ++existing_;
    if (!options_.resume) continue;
    try {
      CellResult r = CellResultFromJson(ReadJsonFile(path));
      if (r.id == c.id && r.fingerprint == c.fingerprint && !r.FailedBySignal()) {
        results_[i] = std::move(r);
        ++reused_;
      }
    } catch (const std::exception&) {
    }
  }
}

// A kept base cell whose checkpoint is gone (demonstrations and checkpoints are not committed, so a
// fresh clone of a results directory has none) or can no longer be read (written by an older difftop)
// is redone when an unfinished cell needs it: training is deterministic, so it gives the same result and
// the dependent finds its base.
void BenchRun::RedoBasesWithoutCheckpoints() {
  int rebuilt = 0;
  for (std::size_t i = 0; i < n_cells_; ++i) {
    const CellSpec& c = plan_.cells[i];
    if (results_[i] || c.base_cell.empty()) continue;
    const auto b = cell_index_.find(c.base_cell);
    if (b == cell_index_.end() || !results_[b->second]) continue;
    if (CheckpointOpens(CheckpointPath(CellDir(out_, c.base_cell) + "/checkpoint"))) continue;
    results_[b->second].reset();
    --reused_;
    ++rebuilt;
  }
  if (options_.progress && rebuilt > 0) {
    std::cerr << "bench: " << Count(rebuilt, "finished base cell", "finished base cells")
              << " will run again: " << (rebuilt == 1 ? "its checkpoint is" : "their checkpoints are")
              << " missing or unreadable and unfinished cells build on " << (rebuilt == 1 ? "it" : "them")
              << "\n";
  }
}

// Demonstration sets: existing files are reused; only those that unfinished cells need are recorded.
void BenchRun::PlanDemos() {
  const std::size_t n = plan_.demos.size();
  demos_state_.assign(n, DemosState::kUnneeded);
  demos_error_.assign(n, "");
  demos_seconds_.assign(n, kNaN);
  for (std::size_t d = 0; d < n; ++d) {
    demos_index_[plan_.demos[d].id] = d;
    if (const std::string timing = DemosTimingPath(out_, plan_.demos[d]); FileExists(timing)) {
      try {
        demos_seconds_[d] = ReadJsonFile(timing).at("seconds").get<double>();
      } catch (const std::exception&) {
      }
    }
  }
  for (std::size_t i = 0; i < n_cells_; ++i) {
    if (plan_.cells[i].demos.empty()) continue;  // a reference row needs none
    const std::size_t d = demos_index_.at(plan_.cells[i].demos);
    if (!results_[i] && demos_state_[d] == DemosState::kUnneeded) {
      demos_state_[d] = DemosReusable(d) ? DemosState::kReady : DemosState::kNeeded;
    }
  }
}

// A cached demonstration file is reused only when it is complete, every dataset matches its checksum and
// its cache key is the one of the spec (the inputs that made it); otherwise it is recorded again, with a
// line on stderr.
bool BenchRun::DemosReusable(std::size_t d) const {
  std::string why;
  if (DemosFileUsable(out_, plan_.demos[d], &why)) return true;
  if (options_.progress && !why.empty()) {
    std::cerr << "demos " << plan_.demos[d].id << ": the cached file is not reused: " << why << "; recording it again\n";
  }
  return false;
}

void BenchRun::PrintStart() const {
  if (!options_.progress) return;
  std::cerr << "bench " << plan_.suite.name << ": " << Count(n_cells_, "cell", "cells") << " ("
            << Count(plan_.tasks.size(), "task", "tasks") << ", "
            << Count(plan_.suite.policies.size(), "policy entry", "policy entries") << ", "
            << Count(plan_.suite.seeds.size(), "seed", "seeds") << "), "
            << static_cast<int>(n_cells_) - reused_ << " to run";
  if (reused_ > 0) std::cerr << " (" << reused_ << " kept from an earlier run)";
  std::cerr << ", " << Count(options_.workers, "worker", "workers") << " x "
            << Count(options_.threads, "thread", "threads") << " -> " << out_ << "\n";
}

// Base cells first (others wait for them), then the cells built on a base (in this project the costlier
// ones, e.g. DiffTOP), then the rest, each group in suite order. Only the order in which cells start
// depends on it, never a result.
std::vector<std::size_t> BenchRun::LaunchOrder() const {
  std::vector<bool> is_base(n_cells_, false);
  for (const CellSpec& c : plan_.cells) {
    if (!c.base_cell.empty()) is_base[cell_index_.at(c.base_cell)] = true;
  }
  std::vector<std::size_t> order;
  for (int group = 0; group < 3; ++group) {
    for (std::size_t i = 0; i < n_cells_; ++i) {
      const int g = is_base[i] ? 0 : !plan_.cells[i].base_cell.empty() ? 1 : 2;
      if (g == group) order.push_back(i);
    }
  }
  return order;
}

// Starts the first runnable job: a needed demonstration set, else the first cell in launch order whose
// demonstrations are ready and whose base has finished. A cell that cannot run (its demonstrations or its
// base failed) is recorded as failed instead, which counts as progress. False when nothing can start now.
bool BenchRun::StartNextJob() {
  for (std::size_t d = 0; d < plan_.demos.size(); ++d) {
    if (demos_state_[d] != DemosState::kNeeded) continue;
    StartDemos(d);
    return true;
  }
  for (const std::size_t i : launch_order_) {
    if (started_[i] || results_[i]) continue;
    if (StartCellOrRecordUnrun(i)) return true;
  }
  return false;
}

void BenchRun::StartDemos(std::size_t d) {
  const DemosSpec& spec = plan_.demos[d];
  const std::string path = out_ + "/" + spec.file;
  WriteFileAtomic(DemosSpecPath(out_, spec), ToYaml(spec));
  const std::string log = path.substr(0, path.size() - 3) + ".log";
  const pid_t pid = pool_.Start(exe_, {"bench-cell", "--out", out_, "--demos", spec.file, "--threads", std::to_string(options_.threads)}, log);
  jobs_[pid] = {false, d, log};
  demos_state_[d] = DemosState::kRunning;
}

// False when cell i must wait (for its demonstrations or its base).
bool BenchRun::StartCellOrRecordUnrun(std::size_t i) {
  const CellSpec& c = plan_.cells[i];
  if (!c.demos.empty()) {  // a reference row needs none
    const std::size_t d = demos_index_.at(c.demos);
    if (demos_state_[d] == DemosState::kFailed) {
      RecordUnrun(i, "demonstrations " + c.demos + " failed: " + demos_error_[d]);
      return true;
    }
    if (demos_state_[d] != DemosState::kReady) return false;
  }
  if (!c.base_cell.empty()) {
    const std::optional<CellResult>& base = results_[cell_index_.at(c.base_cell)];
    if (!base) return false;
    if (!base->ok()) {
      RecordUnrun(i, "base " + c.base + " failed: " + FirstLine(base->error));
      return true;
    }
  }
  StartCell(i);
  return true;
}

// With --resume (or on the retry after a signal) an RL cell's unfinished run is kept and resumed.
void BenchRun::StartCell(std::size_t i) {
  const CellSpec& c = plan_.cells[i];
  const std::string dir = CellDir(out_, c.id);
  if (PrepareCellDir(out_, c, options_.resume || !cell_retries_[i].empty()) && options_.progress) {
    std::cerr << c.id << ": resuming its unfinished RL run\n";
  }
  const pid_t pid = pool_.Start(exe_, {"bench-cell", "--out", out_, "--cell", c.id, "--threads", std::to_string(options_.threads)}, dir + "/log.txt");
  jobs_[pid] = {true, i, dir + "/log.txt"};
  started_[i] = true;
}

// A worker killed by a signal other than an interruption (SIGKILL from the OOM killer, a crash) is
// started once more; the reason is kept for the cell's record. False when the job had its retry.
bool BenchRun::RetryAfterSignal(const Job& job, const ProcessPool::Exit& exit) {
  if (!WIFSIGNALED(exit.status)) return false;
  std::vector<std::string>& retries = job.is_cell ? cell_retries_[job.index] : demos_retries_[job.index];
  if (!retries.empty()) return false;
  const std::string tail = LogTail(job.log, 2);
  retries.push_back(DescribeExit(exit.status) + " after " + FormatDuration(exit.seconds) +
                    (tail.empty() ? "" : "; its log ended with: " + tail));
  const std::string what = job.is_cell ? plan_.cells[job.index].id : "demos " + plan_.demos[job.index].id;
  if (options_.progress) std::cerr << what << ": " << DescribeExit(exit.status) << "; retrying once\n";
  if (job.is_cell) {
    StartCell(job.index);
  } else {
    StartDemos(job.index);
  }
  return true;
}

// A worker ended. One stopped by SIGINT / SIGTERM / SIGHUP interrupts the run: the others are stopped,
// the outputs written, and the run throws (nothing is recorded for the interrupted jobs).
void BenchRun::OnExit(const ProcessPool::Exit& exit) {
  const Job job = jobs_.at(exit.pid);
  jobs_.erase(exit.pid);
  if (IsInterruption(exit.status)) {
    pool_.StopAll();
    WriteOutputsNow();
    throw std::runtime_error("interrupted: a worker was stopped (" + DescribeExit(exit.status) + "); " +
                             std::to_string(finished_) + " of " + std::to_string(n_cells_) +
                             " cells are recorded in " + out_ + "; continue with --resume");
  }
  if (RetryAfterSignal(job, exit)) return;
  if (job.is_cell) {
    OnCellExit(job, exit);
  } else {
    OnDemosExit(job, exit);
  }
}

void BenchRun::OnDemosExit(const Job& job, const ProcessPool::Exit& exit) {
  const DemosSpec& spec = plan_.demos[job.index];
  const bool ok = ExitedWithZero(exit.status) && FileExists(out_ + "/" + spec.file);
  if (ok) {
    demos_state_[job.index] = DemosState::kReady;
    demos_seconds_[job.index] = exit.seconds;
    Json timing;
    timing["seconds"] = exit.seconds;
    WriteFileAtomic(DemosTimingPath(out_, spec), DumpJson(timing) + "\n");
  } else {
    demos_state_[job.index] = DemosState::kFailed;
    demos_error_[job.index] = DescribeExit(exit.status) + ": " + LogTail(job.log, 3);
    for (const std::string& why : demos_retries_[job.index]) demos_error_[job.index] += " (retried after: " + why + ")";
  }
  if (options_.progress) {
    std::cerr << "demos " << spec.id << " (" << spec.episodes << " episodes): "
              << (ok ? "recorded in " + FormatDuration(exit.seconds) : "FAILED: " + demos_error_[job.index])
              << "\n";
  }
}

// The cell's result.json as its worker wrote it; a worker that crashed (or wrote no readable result) is
// recorded as failed with its exit and the end of its log.
void BenchRun::OnCellExit(const Job& job, const ProcessPool::Exit& exit) {
  const CellSpec& c = plan_.cells[job.index];
  const std::string result_path = CellDir(out_, c.id) + "/result.json";
  std::optional<CellResult> r;
  if (ExitedWithZero(exit.status) && FileExists(result_path)) {
    try {
      r = CellResultFromJson(ReadJsonFile(result_path));
      if (r->id != c.id) r.reset();
    } catch (const std::exception&) {
      r.reset();
    }
  }
  if (!r) {
    CellResult failed = ResultOf(c);
    const std::string tail = LogTail(job.log, 4);
    failed.error = DescribeExit(exit.status) + (tail.empty() ? "" : "; its log ends with:\n" + tail);
    failed.total_s = exit.seconds;
    if (WIFSIGNALED(exit.status)) failed.signal = WTERMSIG(exit.status);
    r = std::move(failed);
  }
  if (!cell_retries_[job.index].empty() || !r->ok() || !FileExists(result_path)) {
    r->retries = cell_retries_[job.index];
    WriteResult(result_path, *r);
  }
  Record(job.index, std::move(*r), exit.seconds, true);
}

// Stores the result, prints the progress line (with the ETA from the cells that ran so far) and rewrites
// the outputs. `spawned`: the cell ran in a worker (rather than failing before it could start).
void BenchRun::Record(std::size_t i, CellResult r, double seconds, bool spawned) {
  if (spawned) {
    ++ran_;
    ran_seconds_ += seconds;
  }
  ++finished_;
  ++recorded_now_;
  if (options_.progress) {
    std::string line = "[" + std::to_string(finished_) + "/" + std::to_string(n_cells_) + "] " + r.id + ": " +
                       CellLine(r, plan_.suite.success);
    if (spawned) line += " in " + FormatDuration(seconds);
    line += " (elapsed " + FormatDuration(SecondsSince(start_));
    const int remaining = static_cast<int>(n_cells_) - finished_;
    if (remaining > 0 && ran_ > 0) {
      const double per_cell = ran_seconds_ / ran_;
      line += ", ETA " + FormatDuration(per_cell * remaining / std::min(options_.workers, remaining));
    }
    std::cerr << line << ")\n";
    for (const std::string& w : r.warnings) std::cerr << "  warning: " << w << "\n";
  }
  results_[i] = std::move(r);
  WriteOutputsNow();
  if (options_.kill_after_cells > 0 && recorded_now_ >= options_.kill_after_cells) ::raise(SIGKILL);
}

// A cell recorded as failed without running (its base or its demonstrations failed).
void BenchRun::RecordUnrun(std::size_t i, const std::string& error) {
  const CellSpec& c = plan_.cells[i];
  CellResult r = UnrunCellResult(c, error);
  RecordUnrunCell(out_, c, r);
  started_[i] = true;
  Record(i, std::move(r), 0.0, false);
}

void BenchRun::WriteOutputsNow() const {
  WriteOutputs(plan_, out_, results_, demos_seconds_, options_.workers, options_.threads, SecondsSince(start_));
}

BenchSummary BenchRun::Summary() const {
  BenchSummary s;
  s.cells = static_cast<int>(n_cells_);
  s.reused = reused_;
  for (const std::optional<CellResult>& r : results_) {
    if (r && r->ok()) ++s.ok;
    if (r && !r->ok()) ++s.failed;
  }
  s.wall_s = SecondsSince(start_);
  return s;
}

// ---- One cell in a worker (RunCell).

TrainRequest CellTrainRequest(const std::string& out_dir, const CellSpec& spec, const TaskConfig& task,
                              bool progress) {
  TrainRequest request;
  request.config_path = spec.policy_config;
  request.obs_mode = spec.obs;
  request.demos_path = out_dir + "/" + spec.demos_file;
  request.out_dir = CellDir(out_dir, spec.id) + "/checkpoint";
  request.task_name = task.name;
  request.task_config_yaml = RecordedTaskYaml(task);
  request.overrides = spec.set;
  request.steps = spec.steps;
  request.seed = spec.train_seed;
  if (!spec.base_cell.empty()) request.base_dir = CellDir(out_dir, spec.base_cell) + "/checkpoint";
  request.progress = progress;
  if (spec.validation_eval.enabled()) {
    // The same evaluation code as the cell's evaluation, on the first validation seeds (docs/protocol.md).
    EvalOptions eval;
    eval.stop_after_success_steps = spec.stop_after_success_steps;
    eval.progress = false;
    eval.label = "validation " + spec.id;
    request.validation_eval = spec.validation_eval;
    request.evaluate =
        ValidationEvaluator(task, spec.validation_eval, eval, {CellDir(out_dir, spec.id) + "/cell.yaml"});
  }
  return request;
}

// Evaluates the first `spec.videos` seeds again with videos; a rollout that differs from its evaluation
// episode, or a video error, is a warning (never a failure).
void RecordVideos(Policy* policy, const TaskConfig& task, const CellSpec& spec,
                  const std::vector<uint64_t>& seeds, EvalOptions options, const std::string& dir,
                  CellResult* r) {
  try {
    options.label = "videos " + spec.id;
    options.video_episodes = spec.videos;
    options.video_dir = dir + "/videos";
    const std::vector<uint64_t> video_seeds(seeds.begin(),
                                            seeds.begin() + std::min<std::size_t>(spec.videos, seeds.size()));
    const std::vector<EpisodeRecord> again = Evaluate(policy, task, video_seeds, options);
    for (std::size_t i = 0; i < again.size(); ++i) {
      if (DeterministicText(again[i]) != DeterministicText(r->episodes[i])) {
        r->warnings.push_back(
            "the video rollout of seed " + std::to_string(video_seeds[i]) +
            " differs from its evaluation episode (the policy or env is not deterministic)");
      }
    }
  } catch (const std::exception& e) {
    r->warnings.push_back(std::string("videos: ") + e.what());
  }
}

}  // namespace

std::string CellDir(const std::string& out_dir, const std::string& cell_id) {
  return out_dir + "/cells/" + cell_id;
}

std::string DemosSpecPath(const std::string& out_dir, const DemosSpec& spec) {
  const std::string p = out_dir + "/" + spec.file;
  return p.substr(0, p.size() - 3) + ".yaml";
}

Json CellResultToJson(const CellResult& r) {
  Json j;
  j["cell"] = r.id;
  j["fingerprint"] = r.fingerprint;
  j["task"] = r.task;
  j["obs"] = r.obs;
  j["policy"] = r.policy;
  j["policy_kind"] = r.policy_kind;
  j["train_seed"] = r.train_seed;
  j["base"] = StringOrNull(r.base);
  j["status"] = EnumName(r.status);
  j["error"] = StringOrNull(r.error);
  j["warnings"] = r.warnings;
  j["retries"] = r.retries;
  j["signal"] = r.signal == 0 ? Json() : Json(r.signal);
  Json& train = j["train"];
  train["steps"] = r.train.steps;
  train["first_loss"] = r.train.first_loss;
  train["final_train_loss"] = r.train.final_train_loss;
  train["final_val_loss"] = r.train.final_val_loss;
  Json& timing = j["timing"];
  timing["train_s"] = r.train_s;
  timing["validation_eval_s"] = r.train.eval_seconds;
  timing["eval_s"] = r.eval_s;
  timing["video_s"] = r.video_s;
  timing["total_s"] = r.total_s;
  j["episodes"] = Json::array();
  for (const EpisodeRecord& e : r.episodes) j["episodes"].push_back(EpisodeToJson(e));
  return j;
}

CellResult CellResultFromJson(const Json& j) {
  CellResult r;
  r.id = j.at("cell").get<std::string>();
  r.fingerprint = j.at("fingerprint").get<std::string>();
  r.task = j.at("task").get<std::string>();
  r.obs = j.at("obs").get<std::string>();
  r.policy = j.at("policy").get<std::string>();
  r.policy_kind = j.at("policy_kind").get<std::string>();
  r.train_seed = j.at("train_seed").get<uint64_t>();
  r.base = StringOrEmpty(j.at("base"));
  const std::string status = j.at("status").get<std::string>();
  const std::optional<CellState> state = ParseEnum<CellState>(status);
  if (!state || *state == CellState::kPending) {
    throw std::invalid_argument("status must be \"ok\" or \"failed\", not \"" + status + "\"");
  }
  r.status = *state;
  r.error = StringOrEmpty(j.at("error"));
  r.warnings = j.at("warnings").get<std::vector<std::string>>();
  if (j.contains("retries")) r.retries = j.at("retries").get<std::vector<std::string>>();
  if (j.contains("signal") && !j.at("signal").is_null()) r.signal = j.at("signal").get<int>();
  const Json& train = j.at("train");
  r.train.steps = train.at("steps").get<int64_t>();
  r.train.first_loss = NumberOrNaN(train.at("first_loss"));
  r.train.final_train_loss = NumberOrNaN(train.at("final_train_loss"));
  r.train.final_val_loss = NumberOrNaN(train.at("final_val_loss"));
  const Json& timing = j.at("timing");
  r.train_s = timing.at("train_s").get<double>();
  if (timing.contains("validation_eval_s")) r.train.eval_seconds = timing.at("validation_eval_s").get<double>();
  r.eval_s = timing.at("eval_s").get<double>();
  r.video_s = timing.at("video_s").get<double>();
  r.total_s = timing.at("total_s").get<double>();
  for (const Json& e : j.at("episodes")) r.episodes.push_back(EpisodeFromJson(e));
  return r;
}

void RunDemosJob(const std::string& out_dir, const DemosSpec& spec, bool progress) {
  const TaskConfig task = LoadTaskConfig(spec.task_path, spec.set);
  RecordOptions options;
  options.episodes = spec.episodes;
  options.observations = {spec.obs};
  options.progress = progress;
  options.cache_key = spec.cache_key;
  options.require_kept = true;
  const std::string path = out_dir + "/" + spec.file;
  MakeDirs(DirName(path));
  const RecordStats stats = RecordDemos(task, options, path);  // atomic: nothing at `path` on failure
  std::cout << "recorded " << stats.kept << " demonstrations of " << spec.task << " (" << spec.obs
            << "); the expert succeeded on " << stats.succeeded << "/" << stats.attempted << " seeds\n";
}

// The seed ranges of a cell spec (written by the planner, possibly edited since): the seeds training may
// evaluate on (the validation range, and the in-training evaluation's seeds) never reach the demonstration
// or test seeds, and the evaluation seeds are not the demonstrations'. ConfigError located in cell.yaml.
void CheckCellSeedRanges(const std::string& out_dir, const CellSpec& spec, const TaskConfig& task) {
  const SourceLocation where{CellDir(out_dir, spec.id) + "/cell.yaml"};
  if (spec.validation_episodes > 0) {
    CheckTuningSeeds(EvalSeeds(task, spec.validation_seed_start, spec.validation_episodes), task, where);
  }
  if (spec.validation_eval.enabled()) ValidationSeeds(task, spec.validation_eval, where);
  if (spec.eval_split == EvalSplit::kValidation) {
    CheckTuningSeeds(EvalSeeds(task, spec.eval_seed_start, spec.eval_episodes), task, where);
  }
}

// Trains the cell (nothing for a reference row) and loads the policy it evaluates, with the seeds its
// training used (none for a reference row).
std::unique_ptr<Policy> TrainOrMakePolicy(const std::string& out_dir, const CellSpec& spec, const TaskConfig& task,
                                          bool progress, std::string* stage, CellResult* r,
                                          std::vector<uint64_t>* train_seeds) {
  if (IsReferenceKind(spec.policy_kind)) return MakeReferencePolicy(spec.policy_kind, task, spec.obs);
  const TrainRequest request = CellTrainRequest(out_dir, spec, task, progress);
  if (!FileExists(request.demos_path)) {
    throw DataError({request.demos_path}, "the demonstrations of " + spec.demos + " are missing");
  }
  *stage = "training";
  const Clock::time_point t0 = Clock::now();
  r->train = Policies().Train(spec.policy_kind, request).summary;
  r->train_s = SecondsSince(t0);
  *stage = "evaluation";
  std::unique_ptr<Policy> policy = Policies().Load(request.out_dir);  // the checkpoint rule: last
  *train_seeds = ReadPolicyMetadata(CheckpointReader(CheckpointPath(request.out_dir))).train_seeds;
  return policy;
}

// The steps of a cell: setup (task config, seed ranges, request, demonstrations), training (none for a
// reference row), evaluation of the last checkpoint as reloaded from disk, videos. A step that throws
// makes the cell failed with "<step>: <what>".
CellResult RunCell(const std::string& out_dir, const CellSpec& spec, bool progress) {
  if (spec.is_rl()) return RunRlCell(out_dir, spec, progress);
  const Clock::time_point start = Clock::now();
  CellResult r = ResultOf(spec);
  const std::string dir = CellDir(out_dir, spec.id);
  MakeDirs(dir);
  std::string stage = "setup";
  try {
    const TaskConfig task = LoadTaskConfig(spec.task_path, spec.set);
    CheckCellSeedRanges(out_dir, spec, task);
    std::vector<uint64_t> train_seeds;
    std::unique_ptr<Policy> policy = TrainOrMakePolicy(out_dir, spec, task, progress, &stage, &r, &train_seeds);
    stage = "evaluation";
    Clock::time_point t0 = Clock::now();
    const std::vector<uint64_t> seeds = EvalSeeds(task, spec.eval_seed_start, spec.eval_episodes);
    CheckSeedsDisjoint(seeds, task, train_seeds);
    EvalOptions eval;
    eval.stop_after_success_steps = spec.stop_after_success_steps;
    eval.progress = progress;
    eval.label = "eval " + spec.id;
    r.episodes = Evaluate(policy.get(), task, seeds, eval);
    r.eval_s = SecondsSince(t0);

    if (spec.videos > 0) {
      t0 = Clock::now();
      RecordVideos(policy.get(), task, spec, seeds, eval, dir, &r);
      r.video_s = SecondsSince(t0);
    }
    r.status = CellState::kOk;
  } catch (const std::exception& e) {
    r.status = CellState::kFailed;
    r.error = stage + ": " + e.what();
  }
  r.total_s = SecondsSince(start);
  WriteResult(dir + "/result.json", r);
  return r;
}

std::string DemosTimingPath(const std::string& out_dir, const DemosSpec& d) {
  std::string p = out_dir + "/" + d.file;
  return p.substr(0, p.size() - 3) + ".time.json";
}

// A cached file of an older difftop (no cache key), of other inputs or damaged (a checksum, a truncated
// dataset) is removed; the caller records it again.
bool DemosFileUsable(const std::string& out_dir, const DemosSpec& spec, std::string* why) {
  const std::string path = out_dir + "/" + spec.file;
  why->clear();
  if (!FileExists(path)) return false;
  try {
    const DemoFileInfo info = VerifyDemoFile(path);
    if (info.cache_key != spec.cache_key) {
      *why = info.cache_key.empty() ? "it has no cache key (written by an older difftop)"
                                    : "its cache key " + info.cache_key + " is not " + spec.cache_key +
                                          " (made from other inputs)";
    }
  } catch (const std::exception& e) {
    *why = e.what();
  }
  if (why->empty()) return true;
  std::error_code ec;
  fs::remove(path, ec);
  return false;
}

// A file of an older difftop with variable-length strings and no whole-file digest does not open
// (core/h5.h).
bool CheckpointOpens(const std::string& path) {
  if (!FileExists(path)) return false;
  try {
    const CheckpointReader reader(path);
    return true;
  } catch (const std::exception&) {
    return false;
  }
}

CellResult UnrunCellResult(const CellSpec& spec, const std::string& error) {
  CellResult r = ResultOf(spec);
  r.error = error;
  return r;
}

bool PrepareCellDir(const std::string& out_dir, const CellSpec& spec, bool keep_unfinished_rl_run) {
  const std::string dir = CellDir(out_dir, spec.id), spec_path = dir + "/cell.yaml";
  const std::string text = ToYaml(spec);
  const bool keep = keep_unfinished_rl_run && spec.is_rl() && FileExists(spec_path) && ReadFile(spec_path) == text &&
                    FileExists(RlCheckpointPath(RlRunDir(out_dir, spec.id)));
  if (keep) {
    std::error_code ec;
    fs::remove(dir + "/result.json", ec);
    return true;
  }
  fs::remove_all(dir);
  MakeDirs(dir);
  WriteFileAtomic(spec_path, text);
  return false;
}

void RecordUnrunCell(const std::string& out_dir, const CellSpec& spec, const CellResult& result) {
  const std::string dir = CellDir(out_dir, spec.id);
  fs::remove_all(dir);
  MakeDirs(dir);
  WriteFileAtomic(dir + "/cell.yaml", ToYaml(spec));
  WriteCellResult(dir + "/result.json", result);
}

void WriteCellResult(const std::string& path, const CellResult& result) {
  WriteFileAtomic(path, DumpJson(CellResultToJson(result)) + "\n");
}

void WriteBenchOutputs(const SuitePlan& plan, const std::string& out_dir,
                       const std::vector<std::optional<CellResult>>& results, const std::vector<double>& demos_seconds,
                       int workers, int threads, double wall_s) {
  WriteOutputs(plan, out_dir, results, demos_seconds, workers, threads, wall_s);
}

std::string ResolvedSuiteText(const SuitePlan& plan) {
  return "# The resolved suite (difftop bench)\n" + ToYaml(plan.suite);
}

BenchSummary RunBench(const SuitePlan& plan, const RunnerOptions& options) {
  return BenchRun(plan, options).Run();
}

}  // namespace difftop
