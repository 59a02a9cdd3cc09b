#include "apps/cell_job.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <map>
#include <stdexcept>
#include <thread>

#include "apps/process_pool.h"
#include "core/atomic_file.h"
#include "core/errors.h"
#include "core/format.h"
#include "core/json_io.h"
#include "core/paths.h"
#include "core/yaml_io.h"
#include "learning/policy_checkpoint.h"

namespace difftop {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// A lock that another process holds (FileLock did not get it in time).
struct LockBusy : std::runtime_error {
  explicit LockBusy(const std::string& path) : std::runtime_error(path) {}
};

// An flock on a file, released by the destructor. Shared or exclusive; without waiting, or polling up to
// `wait_s` seconds (a negative value: forever).
class FileLock {
 public:
  FileLock(const std::string& path, bool exclusive, double wait_s) : path_(path) {
    MakeDirs(DirName(path));
    fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd_ < 0)
      throw ConfigError({path}, std::string("cannot create the lock file: ") + std::strerror(errno));
    const int op = exclusive ? LOCK_EX : LOCK_SH;
    if (wait_s < 0) {
      if (::flock(fd_, op) != 0) Fail(errno);
      return;
    }
    const Clock::time_point t0 = Clock::now();
    while (::flock(fd_, op | LOCK_NB) != 0) {
      if (errno != EWOULDBLOCK) Fail(errno);
      if (SecondsSince(t0) >= wait_s) Fail(EWOULDBLOCK);
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  }
  ~FileLock() {
    if (fd_ >= 0) ::close(fd_);  // releases the lock
  }
  FileLock(const FileLock&) = delete;
  FileLock& operator=(const FileLock&) = delete;

  // Whether another process holds a lock on `path` that excludes an exclusive one (probing, never
  // waiting; false when the file does not exist).
  static bool HeldByOther(const std::string& path) {
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) return false;
    const bool held = ::flock(fd, LOCK_EX | LOCK_NB) != 0 && errno == EWOULDBLOCK;
    ::close(fd);
    return held;
  }

 private:
  [[noreturn]] void Fail(int err) {
    ::close(fd_);
    fd_ = -1;
    if (err == EWOULDBLOCK) throw LockBusy(path_);
    throw ConfigError({path_}, std::string("cannot lock: ") + std::strerror(err));
  }

  std::string path_;
  int fd_ = -1;
};

// <out>/.locks/<id with '/' as '%'>.lock
std::string CellLockPath(const std::string& out_dir, const std::string& id) {
  std::string name = id;
  for (char& c : name) {
    if (c == '/') c = '%';
  }
  return out_dir + "/.locks/" + name + ".lock";
}

std::size_t CellIndex(const SuitePlan& plan, const std::string& id) {
  for (std::size_t i = 0; i < plan.cells.size(); ++i) {
    if (plan.cells[i].id == id) return i;
  }
  throw ConfigError({"--cell"}, "no cell '" + id + "' in suite " + plan.suite.name +
                                    " (`difftop bench --suite <S> --list-cells` lists its " +
                                    std::to_string(plan.cells.size()) + " cells)");
}

std::size_t DemosIndex(const SuitePlan& plan, const std::string& id) {
  for (std::size_t d = 0; d < plan.demos.size(); ++d) {
    if (plan.demos[d].id == id) return d;
  }
  throw ConfigError({"--demos"}, "no demonstration set '" + id + "' in suite " + plan.suite.name);
}

// A job of a child `bench-cell` with its log, retried once after a signal other than an interruption.
// Returns the last exit; `*retries` gets why earlier attempts were retried (the runner's wording).
ProcessPool::Exit RunWorker(const std::string& exe, const std::vector<std::string>& args,
                            const std::string& log, const std::string& what, bool progress,
                            std::vector<std::string>* retries) {
  while (true) {
    ProcessPool pool;
    pool.Start(exe, args, log);
    const ProcessPool::Exit exit = pool.WaitAny();
    if (IsInterruption(exit.status)) {
      throw std::runtime_error(what + " was interrupted (" + DescribeExit(exit.status) +
                               "); nothing is recorded: run it again (or --resume)");
    }
    if (!WIFSIGNALED(exit.status) || !retries->empty()) return exit;
    const std::string tail = LogTail(log, 2);
    retries->push_back(DescribeExit(exit.status) + " after " + FormatDuration(exit.seconds) +
                       (tail.empty() ? "" : "; its log ended with: " + tail));
    if (progress) std::cerr << what << ": " << DescribeExit(exit.status) << "; retrying once\n";
  }
}

// The cell's result as its worker wrote it, or a failed one with the worker's exit and the end of its
// log (as the local runner records it).
CellResult ResultOfWorker(const std::string& out_dir, const CellSpec& c, const ProcessPool::Exit& exit,
                          const std::vector<std::string>& retries) {
  const std::string dir = CellDir(out_dir, c.id);
  const std::string result_path = dir + "/result.json";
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
    CellResult failed = UnrunCellResult(c, "");
    const std::string tail = LogTail(dir + "/log.txt", 4);
    failed.error = DescribeExit(exit.status) + (tail.empty() ? "" : "; its log ends with:\n" + tail);
    failed.total_s = exit.seconds;
    if (WIFSIGNALED(exit.status)) failed.signal = WTERMSIG(exit.status);
    r = std::move(failed);
  }
  if (!retries.empty() || !r->ok() || !FileExists(result_path)) {
    r->retries = retries;
    WriteCellResult(result_path, *r);
  }
  return *r;
}

// Step 4 of the file comment: "" when the base is ready (or there is none), else the error the cell is
// recorded with; throws when the base has not finished.
std::string CheckBase(const SuitePlan& plan, const std::string& out_dir, const CellSpec& c,
                      const std::vector<std::optional<CellResult>>& results) {
  if (c.base_cell.empty()) return "";
  const std::optional<CellResult>& base = results[CellIndex(plan, c.base_cell)];
  const std::string run_base =
      ": run it first (`difftop bench --list-cells --level k` lists the cells of level k, whose bases are "
      "all "
      "in lower levels)";
  if (!base)
    throw std::runtime_error(c.id + ": its base cell " + c.base_cell + " has no result yet" + run_base);
  if (!base->ok()) return "base " + c.base + " failed: " + FirstLine(base->error);
  if (!CheckpointOpens(CheckpointPath(CellDir(out_dir, c.base_cell) + "/checkpoint"))) {
    throw std::runtime_error(c.id + ": the checkpoint of its base cell " + c.base_cell +
                             " is missing or unreadable" + run_base);
  }
  return "";
}

// Steps 5: the cell in a child worker; its result.
CellResult RunCellWorker(const CellSpec& c, const CellJobOptions& options, const std::string& exe) {
  const std::string dir = CellDir(options.out_dir, c.id);
  // An RL cell's unfinished run (a job killed mid-run) is resumed: the cell's lock excludes another job.
  if (PrepareCellDir(options.out_dir, c, true) && options.progress) {
    std::cerr << c.id << ": resuming its unfinished RL run\n";
  }
  std::vector<std::string> retries;
  const ProcessPool::Exit exit = RunWorker(
      exe,
      {"bench-cell", "--out", options.out_dir, "--cell", c.id, "--threads", std::to_string(options.threads)},
      dir + "/log.txt", c.id, options.progress, &retries);
  return ResultOfWorker(options.out_dir, c, exit, retries);
}

std::vector<double> DemosSeconds(const SuitePlan& plan, const std::string& out_dir) {
  std::vector<double> seconds(plan.demos.size(), kNaN);
  for (std::size_t d = 0; d < plan.demos.size(); ++d) {
    const std::string path = DemosTimingPath(out_dir, plan.demos[d]);
    if (!FileExists(path)) continue;
    try {
      seconds[d] = ReadJsonFile(path).at("seconds").get<double>();
    } catch (const std::exception&) {
    }
  }
  return seconds;
}

}  // namespace

std::vector<int> CellLevels(const SuitePlan& plan) {
  std::map<std::string, std::size_t> index;
  for (std::size_t i = 0; i < plan.cells.size(); ++i) index[plan.cells[i].id] = i;
  std::vector<int> level(plan.cells.size(), -1);
  // The planner refuses dependency cycles, so following bases ends.
  for (std::size_t i = 0; i < plan.cells.size(); ++i) {
    int depth = 0;
    for (std::size_t j = i; !plan.cells[j].base_cell.empty(); j = index.at(plan.cells[j].base_cell)) ++depth;
    level[i] = depth;
  }
  return level;
}

std::vector<std::string> ListCells(const SuitePlan& plan, int level) {
  const std::vector<int> levels = CellLevels(plan);
  int max_level = 0;
  for (int l : levels) max_level = std::max(max_level, l);
  std::vector<std::string> ids;
  for (int l = 0; l <= max_level; ++l) {
    if (level >= 0 && l != level) continue;
    for (std::size_t i = 0; i < plan.cells.size(); ++i) {
      if (levels[i] == l) ids.push_back(plan.cells[i].id);
    }
  }
  return ids;
}

std::vector<std::optional<CellResult>> ReadFinishedResults(const SuitePlan& plan,
                                                           const std::string& out_dir) {
  std::vector<std::optional<CellResult>> results(plan.cells.size());
  for (std::size_t i = 0; i < plan.cells.size(); ++i) {
    const CellSpec& c = plan.cells[i];
    const std::string path = CellDir(out_dir, c.id) + "/result.json";
    if (!FileExists(path)) continue;
    try {
      CellResult r = CellResultFromJson(ReadJsonFile(path));
      if (r.id == c.id && r.fingerprint == c.fingerprint) results[i] = std::move(r);
    } catch (const std::exception&) {
    }
  }
  return results;
}

std::vector<bool> CellsToRun(const SuitePlan& plan, const std::string& out_dir,
                             const std::vector<std::optional<CellResult>>& results) {
  const std::size_t n = plan.cells.size();
  std::map<std::string, std::size_t> index;
  for (std::size_t i = 0; i < n; ++i) index[plan.cells[i].id] = i;
  std::vector<bool> run(n);
  for (std::size_t i = 0; i < n; ++i) run[i] = !results[i] || results[i]->FailedBySignal();
  for (bool changed = true; changed;) {  // a base chain: until nothing more is added
    changed = false;
    for (std::size_t i = 0; i < n; ++i) {
      if (!run[i] || plan.cells[i].base_cell.empty()) continue;
      const std::size_t b = index.at(plan.cells[i].base_cell);
      if (run[b]) continue;
      if (CheckpointOpens(CheckpointPath(CellDir(out_dir, plan.cells[b].id) + "/checkpoint"))) continue;
      run[b] = true;
      changed = true;
    }
  }
  return run;
}

void WriteOrCheckSuiteFile(const SuitePlan& plan, const std::string& out_dir) {
  const std::string path = out_dir + "/suite.yaml";
  const std::string text = ResolvedSuiteText(plan);
  if (!FileExists(path)) {
    WriteFileAtomic(path, text);
    return;
  }
  if (ReadFile(path) != text) {
    throw ConfigError({path},
                      "the output directory holds another suite (or the same one with other --set "
                      "values or configs) than suite " +
                          plan.suite.name + ": choose another --out, or pass --suite " + path +
                          " to continue its run");
  }
}

std::string EnsureDemos(const SuitePlan& plan, std::size_t d, const CellJobOptions& options) {
  const DemosSpec& spec = plan.demos[d];
  const std::string out = options.out_dir;
  const std::string path = out + "/" + spec.file;
  const FileLock lock(path.substr(0, path.size() - 3) + ".lock", true, -1);
  std::string why;
  if (DemosFileUsable(out, spec, &why)) return "";
  if (options.progress && !why.empty()) {
    std::cerr << "demos " << spec.id << ": the cached file is not reused: " << why
              << "; recording it again\n";
  }
  WriteFileAtomic(DemosSpecPath(out, spec), ToYaml(spec));
  const std::string log = path.substr(0, path.size() - 3) + ".log";
  const std::string exe = options.executable.empty() ? SelfExecutable() : options.executable;
  std::vector<std::string> retries;
  const ProcessPool::Exit exit = RunWorker(
      exe, {"bench-cell", "--out", out, "--demos", spec.file, "--threads", std::to_string(options.threads)},
      log, "demos " + spec.id, options.progress, &retries);
  std::string error;
  if (ExitedWithZero(exit.status) && FileExists(path)) {
    Json timing;
    timing["seconds"] = exit.seconds;
    WriteFileAtomic(DemosTimingPath(out, spec), DumpJson(timing) + "\n");
  } else {
    error = DescribeExit(exit.status) + ": " + LogTail(log, 3);
    for (const std::string& r : retries) error += " (retried after: " + r + ")";
  }
  if (options.progress) {
    std::cerr << "demos " << spec.id << " (" << spec.episodes << " episodes): "
              << (error.empty() ? "recorded in " + FormatDuration(exit.seconds) : "FAILED: " + error) << "\n";
  }
  return error;
}

CellResult RunCellJob(const SuitePlan& plan, const std::string& cell_id, const CellJobOptions& options) {
  const Clock::time_point start = Clock::now();
  const std::string& out = options.out_dir;
  if (out.empty()) throw ConfigError({"--out"}, "the output directory is empty");
  const std::size_t i = CellIndex(plan, cell_id);
  const CellSpec& c = plan.cells[i];
  const std::string exe = options.executable.empty() ? SelfExecutable() : options.executable;
  if (::access(exe.c_str(), X_OK) != 0) {
    throw ConfigError({exe}, "the worker executable is missing or not executable (it runs `bench-cell`)");
  }
  MakeDirs(out + "/cells");
  MakeDirs(out + "/demos");
  std::optional<FileLock> dir_lock;
  try {
    dir_lock.emplace(out + "/.lock", false, 60.0);
  } catch (const LockBusy&) {
    throw ConfigError({out}, "a local `difftop bench` or a submission holds the output directory (lock " +
                                 out + "/.lock) for more than a minute: wait for it to finish");
  }
  std::optional<FileLock> cell_lock;
  try {
    cell_lock.emplace(CellLockPath(out, c.id), true, 2.0);  // a `--status` probe holds it for an instant
  } catch (const LockBusy&) {
    throw ConfigError({"--cell"},
                      "cell " + c.id + " is being run by another job (lock " + CellLockPath(out, c.id) + ")");
  }
  WriteOrCheckSuiteFile(plan, out);
  const std::vector<std::optional<CellResult>> results = ReadFinishedResults(plan, out);
  CellResult r;
  if (!CellsToRun(plan, out, results)[i]) {
    r = *results[i];
    if (options.progress) std::cerr << c.id << ": finished earlier (" << EnumName(r.status) << "), kept\n";
  } else {
    std::string error;
    if (!c.demos.empty()) {
      const std::string why = EnsureDemos(plan, DemosIndex(plan, c.demos), options);
      if (!why.empty()) error = "demonstrations " + c.demos + " failed: " + why;
    }
    if (error.empty()) error = CheckBase(plan, out, c, results);
    if (error.empty()) {
      r = RunCellWorker(c, options, exe);
    } else {
      r = UnrunCellResult(c, error);
      RecordUnrunCell(out, c, r);
    }
  }
  {
    const FileLock collect(out + "/.collect.lock", true, -1);
    CollectOutputs(plan, out, options.threads, SecondsSince(start));
  }
  return r;
}

void CollectOutputs(const SuitePlan& plan, const std::string& out_dir, int threads, double wall_s) {
  WriteBenchOutputs(plan, out_dir, ReadFinishedResults(plan, out_dir), DemosSeconds(plan, out_dir), 1,
                    threads, wall_s);
}

std::vector<CellStatusLine> CellStates(const SuitePlan& plan, const std::string& out_dir,
                                       const std::vector<EngineCellInfo>& engine) {
  const std::vector<std::optional<CellResult>> results = ReadFinishedResults(plan, out_dir);
  std::vector<CellStatusLine> lines;
  for (std::size_t i = 0; i < plan.cells.size(); ++i) {
    const CellSpec& c = plan.cells[i];
    const EngineCellInfo info = i < engine.size() ? engine[i] : EngineCellInfo{};
    const std::string cell_log = CellDir(out_dir, c.id) + "/log.txt";
    CellStatusLine line;
    line.id = c.id;
    if (results[i] && results[i]->ok()) {
      line.state = CellJobState::kDone;
    } else if (FileLock::HeldByOther(CellLockPath(out_dir, c.id)) || info.queued == "running") {
      line = {c.id, CellJobState::kRunning, info.detail, FileExists(cell_log) ? cell_log : info.log};
    } else if (results[i]) {
      line = {c.id, CellJobState::kFailed, results[i]->error, FileExists(cell_log) ? cell_log : ""};
    } else if (info.queued == "pending") {
      line = {c.id, CellJobState::kPending, info.detail, ""};
    } else {
      line = {c.id, CellJobState::kMissing, info.detail, info.log};
    }
    lines.push_back(std::move(line));
  }
  return lines;
}

std::string FormatStatus(const SuitePlan& plan, const std::string& out_dir,
                         const std::vector<CellStatusLine>& states) {
  std::map<CellJobState, int> count;
  for (const CellStatusLine& s : states) ++count[s.state];
  std::string text = "suite " + plan.suite.name + " in " + out_dir + ": " + std::to_string(states.size()) +
                     " cells: " + std::to_string(count[CellJobState::kDone]) + " done, " +
                     std::to_string(count[CellJobState::kFailed]) + " failed, " +
                     std::to_string(count[CellJobState::kRunning]) + " running, " +
                     std::to_string(count[CellJobState::kPending]) + " pending, " +
                     std::to_string(count[CellJobState::kMissing]) + " missing (not queued, no result)\n";
  if (FileLock::HeldByOther(out_dir + "/.lock") && count[CellJobState::kRunning] == 0) {
    text += "a local `difftop bench` (or a submission) holds " + out_dir +
            "/.lock: " + FirstLine(ReadFile(out_dir + "/.lock")) + "\n";
  }
  for (const CellStatusLine& s : states) {
    if (s.state == CellJobState::kDone) continue;
    std::string name = EnumName(s.state);
    name.resize(8, ' ');
    text += name + " " + s.id + (s.detail.empty() ? "" : ": " + FirstLine(s.detail)) + "\n";
    if (s.log.empty()) continue;
    text += "         log " + s.log + "\n";
    if (s.state != CellJobState::kFailed && s.state != CellJobState::kMissing) continue;
    const std::string tail = LogTail(s.log, 3);
    std::size_t at = 0;
    while (at < tail.size()) {
      const std::size_t nl = tail.find('\n', at);
      text += "           | " + tail.substr(at, nl == std::string::npos ? std::string::npos : nl - at) + "\n";
      if (nl == std::string::npos) break;
      at = nl + 1;
    }
  }
  return text;
}

}  // namespace difftop
