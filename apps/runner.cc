#include "apps/runner.h"

#include <fcntl.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <stdexcept>
#include <thread>

#include "apps/policies.h"
#include "apps/report.h"
#include "learning/policy_checkpoint.h"
#include "core/errors.h"
#include "core/paths.h"
#include "core/progress.h"
#include "core/yaml_io.h"
#include "tasks/demos.h"
#include "tasks/registry.h"

namespace difftop {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double SecondsSince(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

Json NumberOrNull(double x) { return std::isfinite(x) ? Json(x) : Json(); }
double NumberOrNaN(const Json& j) { return j.is_null() ? kNaN : j.as_double(); }

std::string Fixed(double x, int digits) {
  char buf[48];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, x);
  return buf;
}

std::string FirstLine(const std::string& s) {
  const std::size_t n = s.find('\n');
  return n == std::string::npos ? s : s.substr(0, n) + " ...";
}

// The last `lines` non-empty lines of a log file (what a crashed worker printed last).
std::string LogTail(const std::string& path, int lines) {
  std::string text;
  try {
    text = ReadFile(path);
  } catch (const DataError&) {
    return "";
  }
  std::vector<std::string> kept;
  std::size_t end = text.size();
  while (end > 0 && static_cast<int>(kept.size()) < lines) {
    const std::size_t start = text.rfind('\n', end - 1);
    const std::size_t from = start == std::string::npos ? 0 : start + 1;
    std::string line = text.substr(from, end - from);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (const std::size_t cr = line.rfind('\r'); cr != std::string::npos) line = line.substr(cr + 1);
    if (!line.empty()) kept.insert(kept.begin(), line);
    if (start == std::string::npos) break;
    end = start;
  }
  std::string out;
  for (const std::string& l : kept) out += (out.empty() ? "" : "\n") + l;
  return out;
}

std::string SelfExecutable() {
  std::error_code ec;
  const fs::path p = fs::read_symlink("/proc/self/exe", ec);
  if (ec)
    throw ConfigError({"/proc/self/exe", 0, 0}, "cannot find this program's executable: " + ec.message());
  return p.string();
}

// fork + exec of `exe args...` with stdout and stderr to `log_path` and stdin from /dev/null. The child
// dies with the parent (PR_SET_PDEATHSIG).
pid_t Spawn(const std::string& exe, const std::vector<std::string>& args, const std::string& log_path) {
  std::vector<std::string> all = {exe};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : all) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t parent = ::getpid();
  std::fflush(stdout);
  std::fflush(stderr);
  const pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error(std::string("fork failed: ") + std::strerror(errno));
  if (pid == 0) {
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (::getppid() != parent) ::_exit(127);
    const int log = ::open(log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int null = ::open("/dev/null", O_RDONLY);
    if (log >= 0) {
      ::dup2(log, STDOUT_FILENO);
      ::dup2(log, STDERR_FILENO);
    }
    if (null >= 0) ::dup2(null, STDIN_FILENO);
    ::execv(argv[0], argv.data());
    const char msg[] = "bench: exec of the difftop executable failed\n";
    [[maybe_unused]] const ssize_t w = ::write(STDERR_FILENO, msg, sizeof(msg) - 1);
    ::_exit(127);
  }
  return pid;
}

std::string DescribeExit(int status) {
  if (WIFEXITED(status)) return "worker exited with status " + std::to_string(WEXITSTATUS(status));
  if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    const char* name = ::strsignal(sig);
    return "worker killed by signal " + std::to_string(sig) + " (" + (name ? name : "?") + ")";
  }
  return "worker ended with wait status " + std::to_string(status);
}

bool IsInterruption(int status) {
  if (!WIFSIGNALED(status)) return false;
  const int sig = WTERMSIG(status);
  return sig == SIGINT || sig == SIGTERM || sig == SIGHUP;
}

std::string CellLine(const CellResult& r, const std::string& success) {
  if (!r.ok()) return "FAILED: " + FirstLine(r.error);
  int k = 0;
  for (const EpisodeRecord& e : r.episodes)
    k += (success == "success_once" ? e.success_once : e.success_at_end) ? 1 : 0;
  const int n = static_cast<int>(r.episodes.size());
  const Interval ci = WilsonInterval(k, n);
  return "success " + Fixed(n ? static_cast<double>(k) / n : 0.0, 2) + " [" + Fixed(ci.lo, 2) + ", " +
         Fixed(ci.hi, 2) + "]";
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
  j.Erase("ms_per_action");
  return j.Dump();
}

std::string DemosTimingPath(const std::string& out_dir, const DemosSpec& d) {
  std::string p = out_dir + "/" + d.file;
  return p.substr(0, p.size() - 3) + ".time.json";
}

// The assembled files: episodes.jsonl, cells.jsonl, timing.json, then the report.
void WriteOutputs(const SuitePlan& plan, const std::string& out,
                  const std::vector<std::optional<CellResult>>& results,
                  const std::vector<double>& demos_seconds, int workers, double wall_s) {
  std::string episodes, cells;
  Json timing = Json::Object();
  timing.Set("suite", plan.suite.name).Set("workers", workers).Set("wall_s", wall_s);
  Json timing_cells = Json::Array();
  for (std::size_t i = 0; i < plan.cells.size(); ++i) {
    const CellSpec& c = plan.cells[i];
    const std::optional<CellResult>& r = results[i];
    CellStatus status{c.id, c.task, c.obs, c.policy, c.policy_kind, c.train_seed, "pending", ""};
    Json t = Json::Object();
    t.Set("cell", c.id).Set("task", c.task).Set("obs", c.obs).Set("policy", c.policy);
    t.Set("policy_kind", c.policy_kind).Set("train_seed", c.train_seed);
    if (r) {
      status.status = r->status;
      status.error = r->error;
      for (const EpisodeRecord& e : r->episodes) {
        episodes += BenchEpisodeToJson({c.policy, c.policy_kind, c.train_seed, e}).Dump() + "\n";
      }
      t.Set("status", r->status).Set("train_steps", r->train.steps).Set("train_s", r->train_s);
      t.Set("eval_s", r->eval_s).Set("video_s", r->video_s).Set("total_s", r->total_s);
      t.Set("eval_episodes", static_cast<int64_t>(r->episodes.size()));
      t.Set("ms_per_action", NumberOrNull(MeanMsPerAction(*r)));
    } else {
      t.Set("status", "pending");
    }
    cells += CellStatusToJson(status).Dump() + "\n";
    timing_cells.push_back(std::move(t));
  }
  timing.Set("cells", std::move(timing_cells));
  Json demos = Json::Array();
  for (std::size_t i = 0; i < plan.demos.size(); ++i) {
    Json d = Json::Object();
    d.Set("id", plan.demos[i].id)
        .Set("episodes", plan.demos[i].episodes)
        .Set("seconds", NumberOrNull(demos_seconds[i]));
    demos.push_back(std::move(d));
  }
  timing.Set("demos", std::move(demos));
  WriteFileAtomic(out + "/episodes.jsonl", episodes);
  WriteFileAtomic(out + "/cells.jsonl", cells);
  WriteFileAtomic(out + "/timing.json", timing.Dump() + "\n");
  WriteReport(out);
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
  Json j = Json::Object();
  j.Set("cell", r.id).Set("fingerprint", r.fingerprint).Set("task", r.task).Set("obs", r.obs);
  j.Set("policy", r.policy).Set("policy_kind", r.policy_kind).Set("train_seed", r.train_seed);
  j.Set("base", r.base.empty() ? Json() : Json(r.base)).Set("status", r.status);
  j.Set("error", r.error.empty() ? Json() : Json(r.error));
  Json warnings = Json::Array();
  for (const std::string& w : r.warnings) warnings.push_back(w);
  j.Set("warnings", std::move(warnings));
  Json train = Json::Object();
  train.Set("steps", r.train.steps).Set("first_loss", NumberOrNull(r.train.first_loss));
  train.Set("final_train_loss", NumberOrNull(r.train.final_train_loss));
  train.Set("final_val_loss", NumberOrNull(r.train.final_val_loss));
  j.Set("train", std::move(train));
  Json timing = Json::Object();
  timing.Set("train_s", r.train_s)
      .Set("eval_s", r.eval_s)
      .Set("video_s", r.video_s)
      .Set("total_s", r.total_s);
  j.Set("timing", std::move(timing));
  Json episodes = Json::Array();
  for (const EpisodeRecord& e : r.episodes) episodes.push_back(EpisodeToJson(e));
  j.Set("episodes", std::move(episodes));
  return j;
}

CellResult CellResultFromJson(const Json& j) {
  CellResult r;
  r.id = j.at("cell").as_string();
  r.fingerprint = j.at("fingerprint").as_string();
  r.task = j.at("task").as_string();
  r.obs = j.at("obs").as_string();
  r.policy = j.at("policy").as_string();
  r.policy_kind = j.at("policy_kind").as_string();
  r.train_seed = static_cast<uint64_t>(j.at("train_seed").as_int64());
  r.base = j.at("base").is_null() ? "" : j.at("base").as_string();
  r.status = j.at("status").as_string();
  if (r.status != "ok" && r.status != "failed") {
    throw std::invalid_argument("status must be \"ok\" or \"failed\", not \"" + r.status + "\"");
  }
  r.error = j.at("error").is_null() ? "" : j.at("error").as_string();
  const Json& warnings = j.at("warnings");
  for (std::size_t i = 0; i < warnings.size(); ++i) r.warnings.push_back(warnings[i].as_string());
  const Json& train = j.at("train");
  r.train.steps = train.at("steps").as_int64();
  r.train.first_loss = NumberOrNaN(train.at("first_loss"));
  r.train.final_train_loss = NumberOrNaN(train.at("final_train_loss"));
  r.train.final_val_loss = NumberOrNaN(train.at("final_val_loss"));
  const Json& timing = j.at("timing");
  r.train_s = timing.at("train_s").as_double();
  r.eval_s = timing.at("eval_s").as_double();
  r.video_s = timing.at("video_s").as_double();
  r.total_s = timing.at("total_s").as_double();
  const Json& episodes = j.at("episodes");
  for (std::size_t i = 0; i < episodes.size(); ++i) r.episodes.push_back(EpisodeFromJson(episodes[i]));
  return r;
}

void RunDemosJob(const std::string& out_dir, const DemosSpec& spec, bool progress) {
  const TaskConfig task = LoadTaskConfig(spec.task_path);
  RecordOptions options;
  options.episodes = spec.episodes;
  options.observations = {spec.obs};
  options.progress = progress;
  const std::string path = out_dir + "/" + spec.file;
  const std::string tmp = path + ".tmp";
  MakeDirs(DirName(path));
  const RecordStats stats = RecordDemos(task, options, tmp);
  if (stats.kept == 0) {
    fs::remove(tmp);
    throw std::runtime_error("the scripted expert of " + spec.task + " succeeded on none of its " +
                             std::to_string(stats.attempted) + " demonstration seeds");
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) throw DataError({path, 0, 0}, "cannot move " + tmp + " into place: " + ec.message());
  std::cout << "recorded " << stats.kept << " demonstrations of " << spec.task << " (" << spec.obs
            << "); the expert succeeded on " << stats.succeeded << "/" << stats.attempted << " seeds\n";
}

CellResult RunCell(const std::string& out_dir, const CellSpec& spec, bool progress) {
  const Clock::time_point start = Clock::now();
  CellResult r;
  r.id = spec.id;
  r.fingerprint = spec.fingerprint;
  r.task = spec.task;
  r.obs = spec.obs;
  r.policy = spec.policy;
  r.policy_kind = spec.policy_kind;
  r.train_seed = spec.train_seed;
  r.base = spec.base;
  r.train.steps = 0;
  const std::string dir = CellDir(out_dir, spec.id);
  MakeDirs(dir);
  std::string stage = "setup";
  try {
    const TaskConfig task = LoadTaskConfig(spec.task_path);
    TrainRequest request;
    request.config_path = spec.policy_config;
    request.obs_mode = spec.obs;
    request.demos_path = out_dir + "/" + spec.demos_file;
    request.out_dir = dir + "/checkpoint";
    request.task_name = task.name;
    request.task_config_yaml = ToYaml(task);
    request.steps = spec.steps;
    request.seed = spec.train_seed;
    if (!spec.base_cell.empty()) request.base_dir = CellDir(out_dir, spec.base_cell) + "/checkpoint";
    request.progress = progress;
    if (!FileExists(request.demos_path)) {
      throw DataError({request.demos_path, 0, 0}, "the demonstrations of " + spec.demos + " are missing");
    }
    stage = "training";
    Clock::time_point t0 = Clock::now();
    {
      const TrainedPolicy trained = Policies().Train(spec.policy_kind, request);
      r.train = trained.summary;
    }
    r.train_s = SecondsSince(t0);

    stage = "evaluation";
    t0 = Clock::now();
    std::unique_ptr<Policy> policy = Policies().Load(request.out_dir);  // the checkpoint rule: last
    const PolicyMetadata meta = ReadPolicyMetadata(CheckpointReader(CheckpointPath(request.out_dir)));
    const std::vector<uint64_t> seeds = EvalSeeds(task, spec.eval_seed_start, spec.eval_episodes);
    CheckSeedsDisjoint(seeds, task, meta.train_seeds);
    EvalOptions eval;
    eval.stop_after_success_steps = spec.stop_after_success_steps;
    eval.progress = progress;
    eval.label = "eval " + spec.id;
    r.episodes = Evaluate(policy.get(), task, seeds, eval);
    r.eval_s = SecondsSince(t0);

    if (spec.videos > 0) {
      t0 = Clock::now();
      try {
        EvalOptions video = eval;
        video.label = "videos " + spec.id;
        video.video_episodes = spec.videos;
        video.video_dir = dir + "/videos";
        const std::vector<uint64_t> video_seeds(
            seeds.begin(), seeds.begin() + std::min<std::size_t>(spec.videos, seeds.size()));
        const std::vector<EpisodeRecord> again = Evaluate(policy.get(), task, video_seeds, video);
        for (std::size_t i = 0; i < again.size(); ++i) {
          if (DeterministicText(again[i]) != DeterministicText(r.episodes[i])) {
            r.warnings.push_back(
                "the video rollout of seed " + std::to_string(video_seeds[i]) +
                " differs from its evaluation episode (the policy or env is not deterministic)");
          }
        }
      } catch (const std::exception& e) {
        r.warnings.push_back(std::string("videos: ") + e.what());
      }
      r.video_s = SecondsSince(t0);
    }
    r.status = "ok";
  } catch (const std::exception& e) {
    r.status = "failed";
    r.error = stage + ": " + e.what();
  }
  r.total_s = SecondsSince(start);
  WriteFileAtomic(dir + "/result.json", CellResultToJson(r).Dump() + "\n");
  return r;
}

BenchSummary RunBench(const SuitePlan& plan, const RunnerOptions& options) {
  const Clock::time_point start = Clock::now();
  if (options.workers < 1) throw ConfigError({"--workers", 0, 0}, "--workers must be >= 1");
  if (options.out_dir.empty()) throw ConfigError({"--out", 0, 0}, "the output directory is empty");
  const std::string exe = options.executable.empty() ? SelfExecutable() : options.executable;
  if (::access(exe.c_str(), X_OK) != 0) {
    throw ConfigError({exe, 0, 0},
                      "the worker executable is missing or not executable (it runs `bench-cell`)");
  }
  const std::string out = options.out_dir;
  const std::string& success = plan.suite.success;
  MakeDirs(out + "/cells");
  MakeDirs(out + "/demos");
  const std::size_t n_cells = plan.cells.size();

  // Earlier results.
  std::vector<std::optional<CellResult>> results(n_cells);
  std::map<std::string, std::size_t> cell_index;
  int existing = 0, reused = 0;
  for (std::size_t i = 0; i < n_cells; ++i) {
    const CellSpec& c = plan.cells[i];
    cell_index[c.id] = i;
    const std::string path = CellDir(out, c.id) + "/result.json";
    if (!FileExists(path)) continue;
    ++existing;
    if (!options.resume) continue;
    try {
      CellResult r = CellResultFromJson(ParseJson(ReadFile(path), path));
      if (r.id == c.id && r.fingerprint == c.fingerprint) {
        results[i] = std::move(r);
        ++reused;
      }
    } catch (const std::exception&) {
      // Unreadable (e.g. written by another version): redo the cell.
    }
  }
  // A kept base cell whose checkpoint is gone (demonstrations and checkpoints are not committed, so a
  // fresh clone of a results directory has none) is redone when an unfinished cell needs it: training
  // is deterministic, so it gives the same result and the dependent finds its base.
  int rebuilt_bases = 0;
  for (std::size_t i = 0; i < n_cells; ++i) {
    const CellSpec& c = plan.cells[i];
    if (results[i] || c.base_cell.empty()) continue;
    const auto b = cell_index.find(c.base_cell);
    if (b == cell_index.end() || !results[b->second]) continue;
    if (FileExists(CheckpointPath(CellDir(out, c.base_cell) + "/checkpoint"))) continue;
    results[b->second].reset();
    --reused;
    ++rebuilt_bases;
  }
  if (options.progress && rebuilt_bases > 0) {
    std::cerr << "bench: " << rebuilt_bases << " finished base cell" << (rebuilt_bases == 1 ? "" : "s")
              << " will run again: " << (rebuilt_bases == 1 ? "its checkpoint is" : "their checkpoints are")
              << " missing and unfinished cells build on " << (rebuilt_bases == 1 ? "it" : "them") << "\n";
  }
  if (!options.resume && existing > 0) {
    throw ConfigError({out, 0, 0}, "the output directory already holds the results of " +
                                       std::to_string(existing) +
                                       " cells: pass --resume to keep the finished ones (cells whose inputs "
                                       "changed are redone), or choose another --out");
  }
  WriteFileAtomic(out + "/suite.yaml", "# The resolved suite (difftop bench)\n" + ToYaml(plan.suite));

  // Demonstration sets: reuse existing files; record only those that unfinished cells need.
  enum class DemosState { kUnneeded, kNeeded, kRunning, kReady, kFailed };
  std::vector<DemosState> demos_state(plan.demos.size(), DemosState::kUnneeded);
  std::vector<std::string> demos_error(plan.demos.size());
  std::vector<double> demos_seconds(plan.demos.size(), kNaN);
  std::map<std::string, std::size_t> demos_index;
  for (std::size_t d = 0; d < plan.demos.size(); ++d) {
    demos_index[plan.demos[d].id] = d;
    if (FileExists(DemosTimingPath(out, plan.demos[d]))) {
      try {
        const Json t = ParseJson(ReadFile(DemosTimingPath(out, plan.demos[d])));
        demos_seconds[d] = t.at("seconds").as_double();
      } catch (const std::exception&) {
      }
    }
    if (FileExists(out + "/" + plan.demos[d].file)) demos_state[d] = DemosState::kReady;
  }
  for (std::size_t i = 0; i < n_cells; ++i) {
    const std::size_t d = demos_index.at(plan.cells[i].demos);
    if (!results[i] && demos_state[d] == DemosState::kUnneeded) demos_state[d] = DemosState::kNeeded;
  }

  const int to_run = static_cast<int>(n_cells) - reused;
  if (options.progress) {
    auto count = [](std::size_t n, const std::string& what) {
      return std::to_string(n) + " " + what + (n == 1 ? "" : "s");
    };
    std::cerr << "bench " << plan.suite.name << ": " << count(n_cells, "cell") << " ("
              << count(plan.tasks.size(), "task") << ", "
              << (plan.suite.policies.size() == 1
                      ? std::string("1 policy entry")
                      : std::to_string(plan.suite.policies.size()) + " policy entries")
              << ", " << count(plan.suite.seeds.size(), "seed") << "), " << to_run << " to run";
    if (reused > 0) std::cerr << " (" << reused << " kept from an earlier run)";
    std::cerr << ", " << options.workers << (options.workers == 1 ? " worker" : " workers") << " -> " << out
              << "\n";
  }

  struct Running {
    pid_t pid;
    bool is_cell;
    std::size_t index;
    Clock::time_point start;
    std::string log;
  };
  std::vector<Running> running;
  std::vector<bool> started(n_cells, false);
  int finished = reused, recorded_now = 0, ran = 0;
  double ran_seconds = 0.0;

  auto record = [&](std::size_t i, CellResult r, double seconds, bool spawned) {
    if (spawned) {
      ++ran;
      ran_seconds += seconds;
    }
    ++finished;
    ++recorded_now;
    if (options.progress) {
      std::string line = "[" + std::to_string(finished) + "/" + std::to_string(n_cells) + "] " + r.id + ": " +
                         CellLine(r, success);
      if (spawned) line += " in " + ProgressBar::FormatDuration(seconds);
      line += " (elapsed " + ProgressBar::FormatDuration(SecondsSince(start));
      const int remaining = static_cast<int>(n_cells) - finished;
      if (remaining > 0 && ran > 0) {
        const double per_cell = ran_seconds / ran;
        line += ", ETA " +
                ProgressBar::FormatDuration(per_cell * remaining / std::min(options.workers, remaining));
      }
      std::cerr << line << ")\n";
      for (const std::string& w : r.warnings) std::cerr << "  warning: " << w << "\n";
    }
    results[i] = std::move(r);
    WriteOutputs(plan, out, results, demos_seconds, options.workers, SecondsSince(start));
    if (options.kill_after_cells > 0 && recorded_now >= options.kill_after_cells) ::raise(SIGKILL);
  };

  // A cell recorded as failed without running (its base or its demonstrations failed).
  auto record_unrun = [&](std::size_t i, const std::string& error) {
    const CellSpec& c = plan.cells[i];
    CellResult r;
    r.id = c.id;
    r.fingerprint = c.fingerprint;
    r.task = c.task;
    r.obs = c.obs;
    r.policy = c.policy;
    r.policy_kind = c.policy_kind;
    r.train_seed = c.train_seed;
    r.base = c.base;
    r.status = "failed";
    r.error = error;
    const std::string dir = CellDir(out, c.id);
    fs::remove_all(dir);
    MakeDirs(dir);
    WriteFileAtomic(dir + "/cell.yaml", ToYaml(c));
    WriteFileAtomic(dir + "/result.json", CellResultToJson(r).Dump() + "\n");
    started[i] = true;
    record(i, std::move(r), 0.0, false);
  };

  auto stop_all = [&]() {
    for (const Running& r : running) ::kill(r.pid, SIGTERM);
    for (const Running& r : running) {
      int status = 0;
      ::waitpid(r.pid, &status, 0);
    }
    running.clear();
  };

  // Launch order: base cells first (others wait for them), then the cells built on a base (in this
  // project the costlier ones, e.g. DiffTOP), then the rest, each group in suite order. Only the
  // order in which cells start depends on it, never a result.
  std::vector<bool> is_base(n_cells, false);
  for (const CellSpec& c : plan.cells) {
    if (!c.base_cell.empty()) is_base[cell_index.at(c.base_cell)] = true;
  }
  std::vector<std::size_t> launch_order;
  for (int group = 0; group < 3; ++group) {
    for (std::size_t i = 0; i < n_cells; ++i) {
      const int g = is_base[i] ? 0 : !plan.cells[i].base_cell.empty() ? 1 : 2;
      if (g == group) launch_order.push_back(i);
    }
  }

  // Starts the first runnable job in launch order; returns false when none can start now.
  auto start_one = [&]() -> bool {
    for (std::size_t d = 0; d < plan.demos.size(); ++d) {
      if (demos_state[d] != DemosState::kNeeded) continue;
      const DemosSpec& spec = plan.demos[d];
      const std::string path = out + "/" + spec.file;
      fs::remove(path + ".tmp");
      WriteFileAtomic(DemosSpecPath(out, spec), ToYaml(spec));
      const std::string log = path.substr(0, path.size() - 3) + ".log";
      const pid_t pid = Spawn(exe, {"bench-cell", "--out", out, "--demos", spec.file}, log);
      running.push_back({pid, false, d, Clock::now(), log});
      demos_state[d] = DemosState::kRunning;
      return true;
    }
    for (const std::size_t i : launch_order) {
      if (started[i] || results[i]) continue;
      const CellSpec& c = plan.cells[i];
      const std::size_t d = demos_index.at(c.demos);
      if (demos_state[d] == DemosState::kFailed) {
        record_unrun(i, "demonstrations " + c.demos + " failed: " + demos_error[d]);
        return true;
      }
      if (demos_state[d] != DemosState::kReady) continue;
      if (!c.base_cell.empty()) {
        const std::optional<CellResult>& base = results[cell_index.at(c.base_cell)];
        if (!base) continue;
        if (!base->ok()) {
          record_unrun(i, "base " + c.base + " failed: " + FirstLine(base->error));
          return true;
        }
      }
      const std::string dir = CellDir(out, c.id);
      fs::remove_all(dir);
      MakeDirs(dir);
      WriteFileAtomic(dir + "/cell.yaml", ToYaml(c));
      const pid_t pid = Spawn(exe, {"bench-cell", "--out", out, "--cell", c.id}, dir + "/log.txt");
      running.push_back({pid, true, i, Clock::now(), dir + "/log.txt"});
      started[i] = true;
      return true;
    }
    return false;
  };

  while (true) {
    while (static_cast<int>(running.size()) < options.workers && start_one()) {
    }
    if (running.empty()) {
      if (!start_one()) break;  // nothing runs and nothing can start: done
      continue;
    }
    // Wait for one of our children.
    std::size_t done = running.size();
    int status = 0;
    while (done == running.size()) {
      for (std::size_t k = 0; k < running.size(); ++k) {
        const pid_t got = ::waitpid(running[k].pid, &status, WNOHANG);
        if (got == running[k].pid) {
          done = k;
          break;
        }
      }
      if (done == running.size()) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    const Running job = running[done];
    running.erase(running.begin() + static_cast<std::ptrdiff_t>(done));
    const double seconds = SecondsSince(job.start);
    if (IsInterruption(status)) {
      stop_all();
      WriteOutputs(plan, out, results, demos_seconds, options.workers, SecondsSince(start));
      throw std::runtime_error("interrupted: a worker was stopped (" + DescribeExit(status) + "); " +
                               std::to_string(finished) + " of " + std::to_string(n_cells) +
                               " cells are recorded in " + out + "; continue with --resume");
    }
    if (!job.is_cell) {
      const DemosSpec& spec = plan.demos[job.index];
      const bool ok = WIFEXITED(status) && WEXITSTATUS(status) == 0 && FileExists(out + "/" + spec.file);
      if (ok) {
        demos_state[job.index] = DemosState::kReady;
        demos_seconds[job.index] = seconds;
        Json t = Json::Object();
        t.Set("seconds", seconds);
        WriteFileAtomic(DemosTimingPath(out, spec), t.Dump() + "\n");
      } else {
        demos_state[job.index] = DemosState::kFailed;
        demos_error[job.index] = DescribeExit(status) + ": " + LogTail(job.log, 3);
      }
      if (options.progress) {
        std::cerr << "demos " << spec.id << " (" << spec.episodes << " episodes): "
                  << (ok ? "recorded in " + ProgressBar::FormatDuration(seconds)
                         : "FAILED: " + demos_error[job.index])
                  << "\n";
      }
      continue;
    }
    const CellSpec& c = plan.cells[job.index];
    const std::string result_path = CellDir(out, c.id) + "/result.json";
    std::optional<CellResult> r;
    if (WIFEXITED(status) && WEXITSTATUS(status) == 0 && FileExists(result_path)) {
      try {
        r = CellResultFromJson(ParseJson(ReadFile(result_path), result_path));
        if (r->id != c.id) r.reset();
      } catch (const std::exception&) {
        r.reset();
      }
    }
    if (!r) {
      CellResult failed;
      failed.id = c.id;
      failed.fingerprint = c.fingerprint;
      failed.task = c.task;
      failed.obs = c.obs;
      failed.policy = c.policy;
      failed.policy_kind = c.policy_kind;
      failed.train_seed = c.train_seed;
      failed.base = c.base;
      failed.status = "failed";
      const std::string tail = LogTail(job.log, 4);
      failed.error = DescribeExit(status) + (tail.empty() ? "" : "; its log ends with:\n" + tail);
      failed.total_s = seconds;
      WriteFileAtomic(result_path, CellResultToJson(failed).Dump() + "\n");
      r = std::move(failed);
    }
    record(job.index, std::move(*r), seconds, true);
  }
  for (std::size_t i = 0; i < n_cells; ++i) {
    DIFFTOP_CHECK_MSG(results[i].has_value(), "bench: cell " + plan.cells[i].id + " was never scheduled");
  }
  WriteOutputs(plan, out, results, demos_seconds, options.workers, SecondsSince(start));

  BenchSummary s;
  s.cells = static_cast<int>(n_cells);
  s.reused = reused;
  for (const std::optional<CellResult>& r : results) {
    if (r && r->ok()) ++s.ok;
    if (r && !r->ok()) ++s.failed;
  }
  s.wall_s = SecondsSince(start);
  return s;
}

}  // namespace difftop
