#include "apps/slurm_launcher.h"

#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <map>
#include <set>
#include <stdexcept>

#include "apps/runner.h"
#include "core/atomic_file.h"
#include "core/errors.h"
#include "core/format.h"
#include "core/json_io.h"
#include "core/paths.h"

namespace difftop {
namespace {

namespace fs = std::filesystem;

// 'text' for a POSIX shell.
std::string ShellQuote(const std::string& text) {
  std::string q = "'";
  for (char c : text) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

// Runs `argv` (looked up on PATH) with stdin from /dev/null; its stdout and stderr together in *output.
// Returns the wait status; -1 when it could not be started (fork or pipe failed, or exec: status 127).
int RunCapture(const std::vector<std::string>& argv, std::string* output) {
  output->clear();
  int fds[2];
  if (::pipe(fds) != 0) return -1;
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(fds[0]);
    ::close(fds[1]);
    return -1;
  }
  if (pid == 0) {
    ::dup2(fds[1], 1);
    ::dup2(fds[1], 2);
    ::close(fds[0]);
    ::close(fds[1]);
    std::vector<char*> args;
    for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    ::execvp(args[0], args.data());
    const std::string msg = "cannot run " + argv[0] + ": " + std::strerror(errno) + "\n";
    [[maybe_unused]] const ssize_t n = ::write(2, msg.data(), msg.size());
    ::_exit(127);
  }
  ::close(fds[1]);
  char buf[4096];
  ssize_t n = 0;
  while ((n = ::read(fds[0], buf, sizeof(buf))) > 0 || (n < 0 && errno == EINTR)) {
    if (n > 0) output->append(buf, static_cast<std::size_t>(n));
  }
  ::close(fds[0]);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  return status;
}

std::string Trim(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ' || s.back() == '\r')) s.pop_back();
  return s;
}

// One submitted array (a line of <out>/slurm/jobs.jsonl).
struct SubmittedArray {
  int submission = 0;
  std::string job;   // Slurm job id of the array
  std::string name;  // "s1-level0"
  std::string kind;  // "demos" or "cells"
  std::string list;  // its items file, relative to <out>/slurm
  int tasks = 0;
  std::string depends;  // the --dependency given, "" for none
};

Json ToJson(const SubmittedArray& a) {
  Json j;
  j["submission"] = a.submission;
  j["job"] = a.job;
  j["array"] = a.name;
  j["kind"] = a.kind;
  j["list"] = a.list;
  j["tasks"] = a.tasks;
  j["depends"] = a.depends;
  return j;
}

std::vector<SubmittedArray> ReadSubmitted(const std::string& out) {
  const std::string path = out + "/slurm/jobs.jsonl";
  if (!FileExists(path)) return {};
  return ReadJsonLinesAs<SubmittedArray>(path, "a submitted array", [](const Json& j) {
    return SubmittedArray{j.at("submission").get<int>(),     j.at("job").get<std::string>(),
                          j.at("array").get<std::string>(),  j.at("kind").get<std::string>(),
                          j.at("list").get<std::string>(),   j.at("tasks").get<int>(),
                          j.at("depends").get<std::string>()};
  });
}

std::vector<std::string> SplitLines(const std::string& text) {
  std::vector<std::string> lines;
  std::size_t at = 0;
  while (at < text.size()) {
    const std::size_t nl = text.find('\n', at);
    lines.push_back(text.substr(at, nl == std::string::npos ? std::string::npos : nl - at));
    if (nl == std::string::npos) break;
    at = nl + 1;
  }
  return lines;
}

// A task of Slurm's queue: "<job>_<task>" -> "<STATE>|<reason>".
struct QueuedTask {
  std::string state, reason;
};

// `squeue` for the given array jobs, one line per task. ok=false (with the output in *note) when squeue
// cannot be run; an empty queue is ok (squeue fails with "Invalid job id" once every job has left it).
std::map<std::string, QueuedTask> QueryQueue(const std::string& squeue,
                                             const std::vector<SubmittedArray>& arrays, bool* ok,
                                             std::string* note) {
  std::map<std::string, QueuedTask> tasks;
  *ok = true;
  if (arrays.empty()) return tasks;
  std::vector<std::string> ids;
  for (const SubmittedArray& a : arrays) ids.push_back(a.job);
  std::string output;
  const int status = RunCapture({squeue, "-h", "-r", "-j", Join(ids, ","), "-o", "%i|%T|%r"}, &output);
  if (status == -1 || !WIFEXITED(status) || WEXITSTATUS(status) == 127) {
    *ok = false;
    *note = "cannot read Slurm's queue (" + squeue + "): " + Trim(output);
    return tasks;
  }
  if (WEXITSTATUS(status) != 0) {
    if (output.find("Invalid job id") != std::string::npos) return tasks;
    *ok = false;
    *note = squeue + " failed: " + Trim(output);
    return tasks;
  }
  for (const std::string& line : SplitLines(output)) {
    const std::size_t a = line.find('|');
    const std::size_t b = line.find('|', a == std::string::npos ? 0 : a + 1);
    if (a == std::string::npos || b == std::string::npos) continue;
    tasks[line.substr(0, a)] = {line.substr(a + 1, b - a - 1), line.substr(b + 1)};
  }
  return tasks;
}

// The sbatch header lines of an array of `tasks` items.
std::string SbatchHeader(const SuitePlan& plan, const SlurmOptions& o, const std::string& out,
                         const std::string& name, int tasks) {
  std::string h = "#SBATCH --job-name=" + ShellQuote("difftop-" + plan.suite.name + "-" + name) + "\n";
  h += "#SBATCH --array=0-" + std::to_string(tasks - 1) +
       (o.array_parallelism > 0 ? "%" + std::to_string(o.array_parallelism) : "") + "\n";
  h += "#SBATCH --output=" + ShellQuote(out + "/slurm/logs/" + name + "_%A_%a.out") + "\n";
  h += "#SBATCH --cpus-per-task=" + std::to_string(o.cpus_per_task) + "\n";
  if (!o.partition.empty()) h += "#SBATCH --partition=" + ShellQuote(o.partition) + "\n";
  if (!o.time.empty()) h += "#SBATCH --time=" + ShellQuote(o.time) + "\n";
  if (!o.mem.empty()) h += "#SBATCH --mem=" + ShellQuote(o.mem) + "\n";
  return h;
}

// <out>/slurm/<name>.sh over the items of <out>/slurm/<name>.txt: `--cell <item>` or `--demos <item>`.
std::string WriteArrayScript(const SuitePlan& plan, const SlurmOptions& o, const std::string& out,
                             const std::string& exe, const std::string& name, const std::string& flag,
                             const std::vector<std::string>& items) {
  const std::string list = out + "/slurm/" + name + ".txt";
  WriteFileAtomic(list, Join(items, "\n") + "\n");
  const std::string script = out + "/slurm/" + name + ".sh";
  std::string text =
      "#!/bin/bash\n# Generated by `difftop bench --launcher slurm` (apps/slurm_launcher.h): suite " +
      plan.suite.name + ", " + std::to_string(items.size()) + " x `" + flag +
      "`, one per array task (line task+1 of " + name + ".txt).\n";
  if (!o.sbatch_args.empty()) text += "# Submitted with the sbatch arguments: " + Join(o.sbatch_args, " ") + "\n";
  text += SbatchHeader(plan, o, out, name, static_cast<int>(items.size()));
  text += "set -euo pipefail\n";
  text += "item=\"$(sed -n \"$((SLURM_ARRAY_TASK_ID + 1))p\" " + ShellQuote(list) + ")\"\n";
  text += "exec " + ShellQuote(exe) + " bench --suite " + ShellQuote(out + "/suite.yaml") + " --out " +
          ShellQuote(out) + " " + flag + " \"$item\" --threads " + std::to_string(o.cpus_per_task) + "\n";
  WriteFileAtomic(script, text);
  fs::permissions(script, fs::perms::owner_exec | fs::perms::group_exec | fs::perms::others_exec,
                  fs::perm_options::add);
  return script;
}

// sbatch --parsable [args] [--dependency=...] script -> the job id.
std::string Sbatch(const SlurmOptions& o, const std::string& script, const std::string& depends,
                   const std::vector<std::string>& submitted) {
  std::vector<std::string> argv = {o.sbatch, "--parsable"};
  for (const std::string& a : o.sbatch_args) argv.push_back(a);
  if (!depends.empty()) argv.push_back("--dependency=" + depends);
  argv.push_back(script);
  std::string output;
  const int status = RunCapture(argv, &output);
  const std::string id = Trim(output).substr(0, Trim(output).find(';'));  // "<id>[;cluster]"
  const bool numeric = !id.empty() && id.find_first_not_of("0123456789") == std::string::npos;
  if (status == -1 || !WIFEXITED(status) || WEXITSTATUS(status) != 0 || !numeric) {
    throw ConfigError({script}, "sbatch failed (" + Join(argv, " ") + "): " + Trim(output) +
                                    (submitted.empty() ? ""
                                                       : "; already submitted and still queued: jobs " +
                                                             Join(submitted, ", ") + " (scancel them)"));
  }
  return id;
}

// Refuses a submission while jobs of an earlier one are still in Slurm's queue.
void CheckNothingQueued(const std::string& out, const SlurmOptions& o) {
  const std::vector<SubmittedArray> arrays = ReadSubmitted(out);
  bool ok = true;
  std::string note;
  const std::map<std::string, QueuedTask> queued = QueryQueue(o.squeue, arrays, &ok, &note);
  if (!ok)
    throw ConfigError({out + "/slurm/jobs.jsonl"}, note + " (needed to check the earlier submissions)");
  std::set<std::string> jobs;
  for (const auto& [task, state] : queued) jobs.insert(task.substr(0, task.find('_')));
  if (jobs.empty()) return;
  const std::vector<std::string> ids(jobs.begin(), jobs.end());
  throw ConfigError({out + "/slurm/jobs.jsonl"},
                    "jobs " + Join(ids, ", ") +
                        " of an earlier submission are still queued or running: wait " +
                        "for them (difftop bench --out " + out + " --status) or cancel them (scancel " +
                        Join(ids, " ") + "), then --resume");
}

// The tasks read <out>/suite.yaml: it must plan the same cells with the same fingerprints.
void CheckSuiteFileReplans(const SuitePlan& plan, const std::string& out) {
  const SuitePlan again = PlanSuite(LoadSuiteConfig(out + "/suite.yaml"));
  bool same = again.cells.size() == plan.cells.size() && ResolvedSuiteText(again) == ResolvedSuiteText(plan);
  for (std::size_t i = 0; same && i < plan.cells.size(); ++i) {
    same = again.cells[i].id == plan.cells[i].id && again.cells[i].fingerprint == plan.cells[i].fingerprint;
  }
  if (!same) {
    throw ConfigError({out + "/suite.yaml"},
                      "the resolved suite does not plan the same cells again (a bug: "
                      "report it with the suite file)");
  }
}

void CheckOptions(const SlurmOptions& o) {
  if (o.cpus_per_task < 1 || o.cpus_per_task > 64) {
    throw ConfigError({"--cpus-per-task"}, "must be in [1, 64] (CPUs of each array task, and its --threads)");
  }
  if (o.array_parallelism < 0) {
    throw ConfigError({"--array-parallelism"},
                      "must be >= 0 (tasks of an array running at once; 0: no limit)");
  }
}

// The demonstration sets that the cells to run need and that are not cached, in plan order.
std::vector<std::string> DemosToRecord(const SuitePlan& plan, const std::string& out,
                                       const std::vector<bool>& run) {
  std::set<std::string> needed;
  for (std::size_t i = 0; i < plan.cells.size(); ++i) {
    if (run[i] && !plan.cells[i].demos.empty()) needed.insert(plan.cells[i].demos);
  }
  std::vector<std::string> ids;
  for (const DemosSpec& d : plan.demos) {
    std::string why;
    if (needed.count(d.id) && !DemosFileUsable(out, d, &why)) ids.push_back(d.id);
  }
  return ids;
}

// Submits the demos array and one array per level, each after the one before; appends jobs.jsonl.
SlurmSubmission SubmitArrays(const SuitePlan& plan, const std::string& out, const SlurmOptions& o,
                             const std::vector<bool>& run) {
  const std::string exe = o.executable.empty() ? SelfExecutable() : fs::absolute(o.executable).string();
  std::vector<SubmittedArray> arrays = ReadSubmitted(out);
  const int n = arrays.empty() ? 1 : arrays.back().submission + 1;
  const std::string prefix = "s" + std::to_string(n) + "-";
  SlurmSubmission s;
  s.cells = static_cast<int>(plan.cells.size());
  std::string previous;  // the job the next array waits for
  auto submit = [&](const std::string& name, const std::string& kind, const std::string& flag,
                    const std::vector<std::string>& items) {
    const std::string script = WriteArrayScript(plan, o, out, exe, prefix + name, flag, items);
    const std::string depends = previous.empty() ? "" : "afterany:" + previous;
    previous = Sbatch(o, script, depends, s.job_ids);
    s.job_ids.push_back(previous);
    arrays.push_back(
        {n, previous, prefix + name, kind, prefix + name + ".txt", static_cast<int>(items.size()), depends});
    std::string text;
    for (const SubmittedArray& a : arrays) text += DumpJson(ToJson(a)) + "\n";
    WriteFileAtomic(out + "/slurm/jobs.jsonl", text);
    if (o.progress) {
      std::cerr << "submitted " << prefix + name << ": job " << previous << ", " << items.size() << " tasks"
                << (depends.empty() ? "" : " after job " + depends.substr(9)) << "\n";
    }
  };
  const std::vector<std::string> demos = DemosToRecord(plan, out, run);
  s.demos = static_cast<int>(demos.size());
  if (!demos.empty()) submit("demos", "demos", "--demos", demos);
  const std::vector<int> levels = CellLevels(plan);
  for (int level = 0;; ++level) {
    std::vector<std::string> items;
    bool any_at_level = false;
    for (std::size_t i = 0; i < plan.cells.size(); ++i) {
      if (levels[i] != level) continue;
      any_at_level = true;
      if (run[i]) items.push_back(plan.cells[i].id);
    }
    if (!any_at_level) break;
    if (items.empty()) continue;
    s.to_run += static_cast<int>(items.size());
    submit("level" + std::to_string(level), "cells", "--cell", items);
  }
  return s;
}

}  // namespace

SlurmSubmission SubmitToSlurm(const SuitePlan& plan, const std::string& out_dir,
                              const SlurmOptions& options) {
  CheckOptions(options);
  if (out_dir.empty()) throw ConfigError({"--out"}, "the output directory is empty");
  MakeDirs(out_dir);
  const std::string out = fs::absolute(out_dir).lexically_normal().string();
  CheckNothingQueued(out, options);
  const DirectoryLock lock(out,
                           "difftop bench --launcher slurm --suite " + plan.suite.name + " --out " + out);
  MakeDirs(out + "/cells");
  MakeDirs(out + "/demos");
  MakeDirs(out + "/slurm/logs");
  const std::vector<std::optional<CellResult>> results = ReadFinishedResults(plan, out);
  int existing = 0;
  for (const CellSpec& c : plan.cells) existing += FileExists(CellDir(out, c.id) + "/result.json") ? 1 : 0;
  if (!options.resume && existing > 0) {
    throw ConfigError({out},
                      "the output directory already holds the results of " + std::to_string(existing) +
                          " cells: pass --resume to keep the finished ones (cells whose inputs changed are "
                          "redone), or choose another --out");
  }
  WriteFileAtomic(out + "/suite.yaml", ResolvedSuiteText(plan));
  CheckSuiteFileReplans(plan, out);
  const std::vector<bool> run = CellsToRun(plan, out, results);
  SlurmSubmission s;
  s.cells = static_cast<int>(plan.cells.size());
  if (std::count(run.begin(), run.end(), true) > 0) s = SubmitArrays(plan, out, options, run);
  CollectOutputs(plan, out, options.cpus_per_task, 0.0);
  return s;
}

std::vector<EngineCellInfo> SlurmCellInfo(const SuitePlan& plan, const std::string& out_dir,
                                          const std::string& squeue, std::string* note) {
  note->clear();
  const std::vector<SubmittedArray> arrays = ReadSubmitted(out_dir);
  if (arrays.empty()) return {};
  bool ok = true;
  const std::map<std::string, QueuedTask> queued = QueryQueue(squeue, arrays, &ok, note);
  std::map<std::string, std::size_t> index;
  for (std::size_t i = 0; i < plan.cells.size(); ++i) index[plan.cells[i].id] = i;
  std::vector<EngineCellInfo> info(plan.cells.size());
  for (const SubmittedArray& a : arrays) {  // later submissions override earlier ones
    if (a.kind != "cells") continue;
    const std::string list = out_dir + "/slurm/" + a.list;
    if (!FileExists(list)) continue;
    const std::vector<std::string> items = SplitLines(ReadFile(list));
    for (std::size_t k = 0; k < items.size(); ++k) {
      const auto cell = index.find(items[k]);
      if (cell == index.end()) continue;
      const std::string task = a.job + "_" + std::to_string(k);
      EngineCellInfo& e = info[cell->second];
      e.log = out_dir + "/slurm/logs/" + a.name + "_" + a.job + "_" + std::to_string(k) + ".out";
      const auto q = queued.find(task);
      if (q != queued.end()) {
        e.queued = q->second.state == "RUNNING" ? "running" : "pending";
        e.detail =
            "Slurm job " + task + " " + q->second.state +
            (q->second.reason.empty() || q->second.reason == "None" ? "" : " (" + q->second.reason + ")");
      } else if (ok) {
        e.queued.clear();
        e.detail = "its Slurm task " + task +
                   " left the queue without a result (cancelled, killed, or out of "
                   "time; --resume --launcher slurm submits it again)";
        if (!FileExists(e.log)) e.log.clear();
      }
    }
  }
  return info;
}

}  // namespace difftop
