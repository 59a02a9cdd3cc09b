// difftop._core's policies and runs: loading, training and evaluating policies (C++ ones and Python
// callables through the same evaluation code), recording demonstrations, the benchmark runner and its
// reports. See python/src/bindings.h.
#include <pybind11/stl.h>

#include <algorithm>
#include <cstdlib>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "apps/data_checks.h"
#include "apps/evaluate.h"
#include "apps/policies.h"
#include "apps/report.h"
#include "apps/runner.h"
#include "apps/suite.h"
#include "core/atomic_file.h"
#include "core/errors.h"
#include "core/format.h"
#include "core/parallel.h"
#include "core/paths.h"
#include "python/src/bindings.h"
#include "python/src/convert.h"
#include "tasks/demos.h"
#include "tasks/registry.h"

namespace difftop::python {
namespace {

// A trained policy loaded from its checkpoint directory.
struct PyPolicy {
  std::string dir;
  std::unique_ptr<LearnedPolicy> policy;
};

// A Python callable (obs dict -> action) behind the Policy interface, so that Evaluate runs it exactly
// as it runs a C++ policy. reset(seed) is called on the callable when it has that method. Act and Reset
// take the GIL; Evaluate runs without it.
class CallablePolicy final : public Policy {
 public:
  CallablePolicy(py::object fn, std::string name, std::string obs_mode, int action_dim)
      : fn_(std::move(fn)), name_(std::move(name)), obs_mode_(std::move(obs_mode)), action_dim_(action_dim) {}
  ~CallablePolicy() override {
    py::gil_scoped_acquire gil;
    fn_ = py::object();
  }
  std::string kind() const override { return name_; }
  std::string observation_mode() const override { return obs_mode_; }
  int action_dim() const override { return action_dim_; }
  void Reset(uint64_t seed) override {
    py::gil_scoped_acquire gil;
    if (py::hasattr(fn_, "reset")) fn_.attr("reset")(seed);
  }
  Eigen::VectorXf Act(const Observation& obs) override {
    py::gil_scoped_acquire gil;
    Observation copy = obs;  // the dict owns its arrays
    const py::object action = fn_(ObservationToDict(std::move(copy), {obs_mode_}));
    return ToAction(action, action_dim_, "the action returned by policy '" + name_ + "'");
  }
  void Save(const std::string&) const override {
    throw std::logic_error("a Python policy is saved by its own code, not by difftop");
  }

 private:
  py::object fn_;
  std::string name_, obs_mode_;
  int action_dim_;
};

EvalSplit ParseSplit(const std::string& text) {
  const std::optional<EvalSplit> split = ParseEnum<EvalSplit>(text);
  if (!split) throw ConfigError({"split"}, "must be one of " + Join(EnumNames<EvalSplit>()) + ", not '" + text + "'");
  return *split;
}

void CheckObsOffered(const TaskConfig& task, const std::string& obs) {
  if (std::find(task.observations.begin(), task.observations.end(), obs) == task.observations.end()) {
    throw ConfigError({"obs"}, "task '" + task.name + "' does not offer observation mode '" + obs + "' (it offers: " +
                                   Join(task.observations) + ")");
  }
}

py::list RecordsToPython(const std::vector<EpisodeRecord>& records) {
  py::list out;
  for (const EpisodeRecord& r : records) out.append(JsonToPython(EpisodeToJson(r)));
  return out;
}

EpisodeRecord RecordFromPython(const py::handle& record) {
  const std::string text = py::module_::import("json").attr("dumps")(record).cast<std::string>();
  try {
    return EpisodeFromJson(ParseJson(text, "<episode record>"));
  } catch (const nlohmann::json::exception& e) {
    throw DataError({"records"}, "not an episode record of difftop.evaluate (" + JsonErrorMessage(e) + "): " + text);
  }
}

// difftop.evaluate: a loaded policy (its checkpoint's task unless `task` is given) or a callable.
py::list Evaluate(const py::object& policy, const std::optional<std::string>& task_name,
                  const std::optional<std::string>& obs, const std::optional<std::string>& out,
                  std::optional<int> episodes, std::optional<int64_t> seed_start, const std::string& split,
                  const std::optional<std::string>& name, int stop_after_success_steps, bool progress,
                  const std::vector<std::string>& overrides) {
  const EvalSplit eval_split = ParseSplit(split);
  EvalOptions options;
  options.stop_after_success_steps = stop_after_success_steps;
  options.progress = progress;
  std::unique_ptr<CallablePolicy> callable;
  Policy* p = nullptr;
  std::vector<uint64_t> train_seeds;
  TaskConfig task;
  if (py::isinstance<PyPolicy>(policy)) {
    PyPolicy& loaded = policy.cast<PyPolicy&>();
    task = task_name ? LoadTaskConfig(*task_name, overrides) : TaskConfigOfCheckpoint(loaded.dir, overrides);
    CheckCheckpointFitsTask(CheckpointPath(loaded.dir), loaded.policy->metadata(), task);
    if (obs && *obs != loaded.policy->observation_mode()) {
      throw ConfigError({"obs"}, "the policy in " + loaded.dir + " observes '" + loaded.policy->observation_mode() +
                                     "', not '" + *obs + "'");
    }
    train_seeds = loaded.policy->metadata().train_seeds;
    p = loaded.policy.get();
  } else {
    if (!py::hasattr(policy, "__call__")) {
      throw ConfigError({"policy"}, "expected a difftop.Policy or a callable obs -> action, got " +
                                        py::repr(policy).cast<std::string>());
    }
    if (!task_name) throw ConfigError({"task"}, "evaluating a Python callable needs task=<name or YAML path>");
    task = LoadTaskConfig(*task_name, overrides);
    const std::string mode = obs.value_or("state");
    CheckObsOffered(task, mode);
    callable = std::make_unique<CallablePolicy>(policy, name.value_or("python"), mode, task.robot.action_dim());
    p = callable.get();
  }
  const std::vector<uint64_t> seeds = EvalSeeds(task, eval_split, seed_start, episodes);
  if (eval_split == EvalSplit::kValidation) {
    CheckTuningSeeds(seeds, task, {"seed_start"});
  } else {
    CheckSeedsDisjoint(seeds, task, train_seeds);
  }
  std::vector<EpisodeRecord> records;
  {
    py::gil_scoped_release release;
    records = difftop::Evaluate(p, task, seeds, options);
  }
  if (out) WriteEpisodesJsonl(*out, records);
  return RecordsToPython(records);
}

py::dict Train(const std::string& task_name, const std::string& kind, const std::string& obs,
               const std::string& demos, const std::string& out, const std::string& config,
               std::optional<int64_t> steps, std::optional<int64_t> seed, const std::string& base,
               const std::vector<std::string>& overrides, bool progress, std::optional<int> threads) {
  if (threads) {
    if (*threads < 1) throw ConfigError({"threads"}, "must be >= 1");
    SetComputeThreads(*threads);
  }
  const TaskConfig task = LoadTaskConfig(task_name, overrides);
  CheckObsOffered(task, obs);
  CheckDemosFitTask(demos, task);
  TrainRequest request;
  request.config_path = config;
  request.obs_mode = obs;
  request.demos_path = demos;
  request.out_dir = out;
  request.task_name = task.name;
  request.task_config_yaml = RecordedTaskYaml(task);
  request.overrides = overrides;
  request.steps = steps;
  if (seed) {
    if (*seed < 0) throw ConfigError({"seed"}, "must be >= 0");
    request.seed = static_cast<uint64_t>(*seed);
  }
  request.progress = progress;
  request.base_dir = base;
  TrainSummary s;
  {
    py::gil_scoped_release release;
    s = Policies().Train(kind, request).summary;
  }
  py::dict d;
  d["steps"] = s.steps;
  d["first_loss"] = s.first_loss;
  d["final_train_loss"] = s.final_train_loss;
  d["final_val_loss"] = s.final_val_loss;
  d["seconds"] = s.seconds;
  d["checkpoint"] = CheckpointPath(out);
  return d;
}

py::dict RecordDemos(const std::string& task_name, int episodes, const std::vector<std::string>& obs,
                     const std::string& out, bool keep_failed, const std::vector<std::string>& overrides,
                     bool progress) {
  if (episodes < 1) throw ConfigError({"episodes"}, "must be >= 1");
  const TaskConfig task = LoadTaskConfig(task_name, overrides);
  for (const std::string& o : obs) CheckObsOffered(task, o);
  RecordOptions options;
  options.episodes = episodes;
  options.observations = obs;
  options.keep_failed = keep_failed;
  options.progress = progress;
  RecordStats s;
  {
    py::gil_scoped_release release;
    s = RecordDemos(task, options, out);
  }
  py::dict d;
  d["attempted"] = s.attempted;
  d["kept"] = s.kept;
  d["dropped"] = s.dropped;
  d["succeeded"] = s.succeeded;
  d["path"] = out;
  return d;
}

// The difftop executable that runs the benchmark's workers: `executable`, else $DIFFTOP_EXECUTABLE, else
// the one built beside this module.
std::string BenchExecutable(const std::string& executable) {
  if (!executable.empty()) return executable;
  if (const char* env = std::getenv("DIFFTOP_EXECUTABLE"); env != nullptr && *env != '\0') return env;
  return DIFFTOP_EXECUTABLE;
}

py::dict Bench(const std::string& suite_name, const std::optional<std::string>& out, int workers,
               std::optional<int> threads, bool resume, const std::vector<std::string>& overrides, bool progress,
               const std::string& executable) {
  if (workers < 1) throw ConfigError({"workers"}, "must be >= 1 (worker processes)");
  if (threads && *threads < 1) throw ConfigError({"threads"}, "must be >= 1");
  SuiteConfig suite = LoadSuiteConfig(suite_name);
  for (const std::string& s : overrides) suite.set.push_back(s);
  const SuitePlan plan = PlanSuite(suite);
  RunnerOptions options;
  options.out_dir = out.value_or("out/" + plan.suite.name);
  options.workers = workers;
  options.threads = threads.value_or(std::max(1, AvailableCores() / workers));
  options.resume = resume;
  options.progress = progress;
  options.executable = BenchExecutable(executable);
  if (!FileExists(options.executable)) {
    throw ConfigError({"executable"}, "the difftop executable " + options.executable +
                                          " does not exist: build it (cmake --build build --target difftop) or "
                                          "pass executable= / set DIFFTOP_EXECUTABLE");
  }
  BenchSummary s;
  {
    py::gil_scoped_release release;
    s = RunBench(plan, options);
  }
  py::dict d;
  d["cells"] = s.cells;
  d["ok"] = s.ok;
  d["failed"] = s.failed;
  d["reused"] = s.reused;
  d["wall_s"] = s.wall_s;
  d["out"] = options.out_dir;
  return d;
}

// Adds evaluation records to a results directory as the column `entry` (training seed `train_seed`),
// replacing that column's earlier episodes of the same task, mode and seed, then rebuilds its report.
std::string AddToResults(const std::string& dir, const py::list& records, const std::string& entry,
                         uint64_t train_seed) {
  if (entry.empty()) throw ConfigError({"entry"}, "must name the table column (e.g. 'torch_bc')");
  if (records.empty()) throw DataError({"records"}, "no episode records to add");
  std::vector<BenchEpisode> added;
  for (const py::handle& r : records) added.push_back({entry, "", train_seed, RecordFromPython(r)});
  for (BenchEpisode& e : added) e.policy_kind = e.record.policy;
  const std::string episodes_path = dir + "/episodes.jsonl", cells_path = dir + "/cells.jsonl";
  std::vector<BenchEpisode> all = FileExists(episodes_path) ? ReadBenchEpisodes(episodes_path) : std::vector<BenchEpisode>{};
  auto same_cell = [&](const BenchEpisode& e, const BenchEpisode& a) {
    return e.policy == a.policy && e.train_seed == a.train_seed && e.record.task == a.record.task &&
           e.record.obs == a.record.obs;
  };
  std::erase_if(all, [&](const BenchEpisode& e) {
    return std::any_of(added.begin(), added.end(), [&](const BenchEpisode& a) { return same_cell(e, a); });
  });
  all.insert(all.end(), added.begin(), added.end());
  MakeDirs(dir);
  std::string text;
  for (const BenchEpisode& e : all) text += DumpJson(BenchEpisodeToJson(e)) + "\n";
  WriteFileAtomic(episodes_path, text);
  if (FileExists(cells_path)) {  // the report counts a column's cells from cells.jsonl when it exists
    std::vector<CellStatus> cells = ReadCellStatuses(cells_path);
    for (const BenchEpisode& a : added) {
      const std::string id = a.record.task + "/" + a.record.obs + "/" + entry + "/seed" + std::to_string(train_seed);
      std::erase_if(cells, [&](const CellStatus& c) { return c.cell == id; });
      cells.push_back({id, a.record.task, a.record.obs, entry, a.policy_kind, train_seed, CellState::kOk, ""});
    }
    std::string lines;
    for (const CellStatus& c : cells) lines += DumpJson(CellStatusToJson(c)) + "\n";
    WriteFileAtomic(cells_path, lines);
  }
  WriteReport(dir);
  return dir + "/table.md";
}

}  // namespace

void BindRuns(py::module_& m) {
  py::class_<PyPolicy>(m, "Policy", "A trained policy (use difftop.load_policy)")
      .def("reset", [](PyPolicy& p, uint64_t seed) { p.policy->Reset(seed); }, py::arg("seed"))
      .def("act",
           [](PyPolicy& p, const py::dict& obs) {
             const Observation o = DictToObservation(obs);
             Eigen::VectorXf a;
             {
               py::gil_scoped_release release;
               a = p.policy->Act(o);
             }
             return py::array_t<float>(a.size(), a.data());
           },
           py::arg("obs"))
      .def_property_readonly("kind", [](const PyPolicy& p) { return p.policy->kind(); })
      .def_property_readonly("observation_mode", [](const PyPolicy& p) { return p.policy->observation_mode(); })
      .def_property_readonly("action_dim", [](const PyPolicy& p) { return p.policy->action_dim(); })
      .def_property_readonly("task", [](const PyPolicy& p) { return p.policy->metadata().task_name; })
      .def_property_readonly("dir", [](const PyPolicy& p) { return p.dir; })
      .def_property_readonly("numerical_failures",
                             [](const PyPolicy& p) { return p.policy->stats().numerical_failures; });

  m.def("load_policy", [](const std::string& dir) { return PyPolicy{dir, Policies().Load(dir)}; }, py::arg("dir"),
        "The trained policy in checkpoint directory `dir` (any registered kind): reset(seed), act(obs) -> action.");
  m.def("policies", [] { return Policies().names(); }, "The registered policy kinds");
  m.def("evaluate", &Evaluate, py::arg("policy"), py::arg("task") = py::none(), py::arg("obs") = py::none(),
        py::arg("out") = py::none(), py::arg("episodes") = py::none(), py::arg("seed_start") = py::none(),
        py::arg("split") = "test", py::arg("name") = py::none(), py::arg("stop_after_success_steps") = 0,
        py::arg("progress") = false, py::arg("set") = std::vector<std::string>{},
        "Evaluates a difftop.Policy (on its checkpoint's task unless `task` is given) or a callable obs -> action\n"
        "(with an optional reset(seed); it needs `task`, `obs` and `name`) with difftop's evaluation code on\n"
        "the task's test seeds (or split='validation'), as `difftop eval`: returns the episode records, and\n"
        "writes them as JSON lines to `out` when given.");
  m.def("train", &Train, py::arg("task"), py::arg("policy"), py::arg("obs"), py::arg("demos"), py::arg("out"),
        py::arg("config") = "", py::arg("steps") = py::none(), py::arg("seed") = py::none(), py::arg("base") = "",
        py::arg("set") = std::vector<std::string>{}, py::arg("progress") = false, py::arg("threads") = py::none(),
        "Trains a registered policy kind on a demonstration file into checkpoint directory `out`, as\n"
        "`difftop train`; returns the training summary.");
  m.def("record_demos", &RecordDemos, py::arg("task"), py::arg("episodes"), py::arg("obs"), py::arg("out"),
        py::arg("keep_failed") = false, py::arg("set") = std::vector<std::string>{}, py::arg("progress") = false,
        "Records scripted-expert demonstrations (HDF5, docs/python.md) on the task's demonstration seeds, as\n"
        "`difftop demos`.");
  m.def("bench", &Bench, py::arg("suite") = "quick", py::arg("out") = py::none(), py::arg("workers") = 1,
        py::arg("threads") = py::none(), py::arg("resume") = false, py::arg("set") = std::vector<std::string>{},
        py::arg("progress") = true, py::arg("executable") = "",
        "Runs a benchmark suite into `out` (default out/<suite>) with `workers` processes, as `difftop bench`;\n"
        "returns the counts of cells (ok, failed, reused).");
  m.def("report", [](const std::string& dir) { WriteReport(dir); return dir + "/table.md"; }, py::arg("dir"),
        "Rebuilds a results directory's tables and plots from its files, as `difftop report`.");
  m.def("add_to_results", &AddToResults, py::arg("dir"), py::arg("records"), py::arg("entry"),
        py::arg("train_seed") = 0,
        "Adds episode records (difftop.evaluate's) to results directory `dir` as the column `entry`, replacing\n"
        "its earlier episodes of the same task, mode and training seed, and rebuilds the tables; returns the\n"
        "path of table.md.");
}

}  // namespace difftop::python
