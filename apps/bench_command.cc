#include <algorithm>
#include <iostream>

#include "apps/cell_job.h"
#include "apps/commands.h"
#include "apps/report.h"
#include "apps/runner.h"
#include "apps/slurm_launcher.h"
#include "apps/suite.h"
#include "core/errors.h"
#include "core/format.h"
#include "core/parallel.h"
#include "core/paths.h"

namespace difftop {
namespace {

int DefaultWorkers() { return AvailableCores(); }

// --suite, else (for the commands that work on an existing --out) <out>/suite.yaml, else quick.
SuitePlan PlanFromArgs(const ParsedArgs& args) {
  std::string name = "quick";
  if (args.has("suite")) {
    name = args.get("suite");
  } else if (args.has("out") && FileExists(args.get("out") + "/suite.yaml")) {
    name = args.get("out") + "/suite.yaml";
  }
  SuiteConfig suite = LoadSuiteConfig(name);
  for (const std::string& s : SetValues(args, {"task", "policy", "rl"})) suite.set.push_back(s);
  return PlanSuite(suite);
}

std::string OutOf(const ParsedArgs& args, const SuitePlan& plan) {
  return args.has("out") ? args.get("out") : "out/" + plan.suite.name;
}

// The options that only one launcher takes: ConfigError at the first one given to the other.
void CheckLauncherOptions(const ParsedArgs& args, bool slurm) {
  const std::vector<std::string> slurm_only = {"partition", "time", "cpus-per-task", "mem", "array-parallelism",
                                               "sbatch-arg"};
  const std::vector<std::string> local_only = {"workers", "threads"};
  for (const std::string& o : slurm ? local_only : slurm_only) {
    if (!args.has(o)) continue;
    throw ConfigError({"--" + o}, slurm ? "not with --launcher slurm (each array task runs one cell with "
                                          "--cpus-per-task threads; --array-parallelism bounds how many run)"
                                        : "only with --launcher slurm");
  }
}

int ListCellsCommand(const ParsedArgs& args) {
  const SuitePlan plan = PlanFromArgs(args);
  const int level = args.has("level") ? args.GetInt("level") : -1;
  if (args.has("level") && level < 0) throw ConfigError({"--level"}, "must be >= 0 (0: the cells without a base)");
  for (const std::string& id : ListCells(plan, level)) std::cout << id << "\n";
  return 0;
}

int CellJobCommand(const ParsedArgs& args) {
  const SuitePlan plan = PlanFromArgs(args);
  CellJobOptions options;
  options.out_dir = OutOf(args, plan);
  options.threads = ApplyThreads(args, 1);
  options.progress = !args.flag("quiet");
  if (args.has("demos")) {
    std::size_t d = 0;
    while (d < plan.demos.size() && plan.demos[d].id != args.get("demos")) ++d;
    if (d == plan.demos.size()) {
      throw ConfigError({"--demos"}, "no demonstration set '" + args.get("demos") + "' in suite " + plan.suite.name +
                                         " (sets are <task>/<obs>)");
    }
    MakeDirs(options.out_dir + "/demos");
    const std::string error = EnsureDemos(plan, d, options);
    if (error.empty()) return 0;
    std::cerr << "difftop bench: demos " << plan.demos[d].id << " failed: " << error << "\n";
    return 1;
  }
  const CellResult r = RunCellJob(plan, args.get("cell"), options);
  std::cout << r.id << ": " << EnumName(r.status) << (r.error.empty() ? "" : ": " + r.error) << "\n";
  return r.ok() ? 0 : kExitCellsFailed;
}

int StatusCommand(const ParsedArgs& args) {
  if (!args.has("out")) throw ConfigError({"--status"}, "needs --out <dir> (the results directory to report on)");
  const std::string out = args.get("out");
  if (!args.has("suite") && !FileExists(out + "/suite.yaml")) {
    throw ConfigError({out}, "no suite.yaml: is this the output directory of `difftop bench`?");
  }
  const SuitePlan plan = PlanFromArgs(args);
  std::string note;
  const std::vector<EngineCellInfo> slurm = SlurmCellInfo(plan, out, "squeue", &note);
  if (!note.empty()) std::cerr << "difftop bench: " << note << "\n";
  std::cout << FormatStatus(plan, out, CellStates(plan, out, slurm));
  return 0;
}

int SlurmCommand(const ParsedArgs& args) {
  const SuitePlan plan = PlanFromArgs(args);
  SlurmOptions o;
  o.partition = args.get("partition");
  o.time = args.get("time");
  o.mem = args.get("mem");
  if (args.has("cpus-per-task")) o.cpus_per_task = args.GetInt("cpus-per-task");
  if (args.has("array-parallelism")) o.array_parallelism = args.GetInt("array-parallelism");
  o.sbatch_args = args.GetAll("sbatch-arg");
  o.resume = args.flag("resume");
  o.progress = !args.flag("quiet");
  const std::string out = OutOf(args, plan);
  const SlurmSubmission s = SubmitToSlurm(plan, out, o);
  std::cout << "bench " << plan.suite.name << ": " << s.cells << " cells, " << s.to_run << " submitted";
  if (s.cells > s.to_run) std::cout << " (" << s.cells - s.to_run << " finished earlier)";
  if (s.demos > 0) std::cout << ", after " << s.demos << " demonstration sets";
  std::cout << (s.job_ids.empty() ? "" : " as Slurm jobs " + Join(s.job_ids, ", ")) << "\n"
            << "follow: difftop bench --out " << out << " --status; tables: " << out
            << "/table.md (rewritten as cells finish; difftop report " << out << ")\n";
  return 0;
}

}  // namespace

Command BenchCommand() {
  Command c;
  c.spec.name = "bench";
  c.spec.summary =
      "run a benchmark suite (tasks x policies x observation modes x seeds) and write its tables";
  c.spec.description =
      "Runs every cell of a suite (tasks/suites/*.yaml; schema in apps/suite.h and tasks/suites/README.md):\n"
      "records the demonstrations of each task and observation mode (or reuses them), trains every policy\n"
      "entry on them for every training seed (the reference rows noop and expert are not trained), evaluates\n"
      "the last checkpoint on the suite's eval_split (the test seeds by default; docs/protocol.md) and writes\n"
      "--out: episodes.jsonl (every episode), table.md and table.csv (the mean over training seeds of each\n"
      "seed's success rate with a 95% t-interval under both success definitions, pooled rates with 95% Wilson\n"
      "intervals, paired differences for the suite's comparisons,\n"
      "the task metrics), timing.md, success.png, loss_<task>_<obs>.png, rollout videos, and the resolved\n"
      "config of the suite and of every cell. The suite file is checked completely before any work starts.\n"
      "Cells run in --workers child processes; the results do not depend on their number. Every finished\n"
      "cell is written atomically, so an interrupted run continues with --resume; a failed cell is recorded\n"
      "with its error and the suite goes on; a worker killed by a signal is retried once. --out is locked\n"
      "while the run writes it. Exit status: 0 when every cell is ok, 3 when some failed (the count is\n"
      "printed), 2 for bad input, 1 for other errors. Shipped suites: " +
      Join(ShippedSuiteNames()) + ".";
  c.spec.options = {
      {"suite", "<name|file.yaml>", "shipped suite name or path of a suite YAML", "quick"},
      {"out", "<dir>", "output directory (the committed reference runs live in results/<suite name>)",
       "out/<suite name>"},
      {"workers", "<n>", "worker processes running cells in parallel",
       std::to_string(DefaultWorkers()) + " (the CPU cores)"},
      ThreadsOption("the CPU cores / --workers (at least 1)"),
      {"resume", "", "keep the finished cells of an earlier run in --out and run the rest", ""},
      SetOption("task.* (every task of the suite), policy.* (every policy entry's config) or, in an RL suite, rl.* "
                "(every agent's RL config)",
                "applies to every cell it plans, after the suite's own set: list; recorded in suite.yaml and each "
                "cell's cell.yaml, config.yaml and task.yaml, and part of every cell's fingerprint"),
      {"quiet", "", "no progress lines", ""},
      {"launcher", "<local|slurm>",
       "local: --workers processes on this machine; slurm: submit Slurm job arrays (README \"Running on a "
       "cluster\"); --out must then be on a shared filesystem",
       "local"},
      {"partition", "<p>", "slurm: sbatch --partition", ""},
      {"time", "<t>", "slurm: sbatch --time of each cell, e.g. 4:00:00", ""},
      {"cpus-per-task", "<c>", "slurm: sbatch --cpus-per-task, and each cell's --threads", "1"},
      {"mem", "<m>", "slurm: sbatch --mem of each cell, e.g. 4G", ""},
      {"array-parallelism", "<k>", "slurm: at most k tasks of each array at once (--array=0-N%k); 0: no limit",
       "0"},
      {"sbatch-arg", "<arg>", "slurm: one more sbatch argument, e.g. --sbatch-arg=--account=robots", "", false,
       true},
      {"cell", "<id>",
       "run this one cell (and its demonstrations when missing) into --out, as a local worker would, then "
       "rewrite the tables: the job of any engine (GNU parallel, HTCondor, Kubernetes)",
       ""},
      {"demos", "<task>/<obs>", "record this demonstration set into --out unless it is cached", ""},
      {"list-cells", "", "print the suite's cell ids, one a line: bases (level 0) before the cells on them", ""},
      {"level", "<k>", "with --list-cells: only the cells of dependency level k (0: no base)", ""},
      {"status", "", "print the done / running / pending / failed cells of --out (and Slurm's queue)", ""},
  };
  c.run = [](const ParsedArgs& args) {
    if (args.flag("status")) return StatusCommand(args);
    if (args.flag("list-cells")) return ListCellsCommand(args);
    if (args.has("cell") || args.has("demos")) return CellJobCommand(args);
    const std::string launcher = args.has("launcher") ? args.get("launcher") : "local";
    if (launcher != "local" && launcher != "slurm") {
      throw ConfigError({"--launcher"}, "must be local or slurm, not '" + launcher + "'");
    }
    CheckLauncherOptions(args, launcher == "slurm");
    if (launcher == "slurm") return SlurmCommand(args);
    const int workers = args.has("workers") ? args.GetInt("workers") : DefaultWorkers();
    if (workers < 1) throw ConfigError({"--workers"}, "must be >= 1 (worker processes)");
    const int threads = args.has("threads") ? ApplyThreads(args, 1) : std::max(1, AvailableCores() / workers);
    SuiteConfig suite = LoadSuiteConfig(args.has("suite") ? args.get("suite") : "quick");
    for (const std::string& s : SetValues(args, {"task", "policy", "rl"})) suite.set.push_back(s);
    const SuitePlan plan = PlanSuite(suite);
    RunnerOptions options;
    options.out_dir = args.has("out") ? args.get("out") : "out/" + plan.suite.name;
    options.workers = workers;
    options.threads = threads;
    options.resume = args.flag("resume");
    options.progress = !args.flag("quiet");
    const BenchSummary s = RunBench(plan, options);
    std::cout << ReadFile(options.out_dir + "/table.md") << "\n"
              << "bench " << plan.suite.name << ": " << s.cells << " cells, " << s.ok << " ok, " << s.failed
              << " failed";
    if (s.reused > 0) std::cout << " (" << s.reused << " kept from an earlier run)";
    std::cout << ", in " << FormatDuration(s.wall_s) << "\nwrote " << options.out_dir
              << (plan.suite.is_rl() ? "/{table.md, table.csv, timing.md, episodes.jsonl, curves/, cells/}\n"
                                     : "/{table.md, table.csv, timing.md, episodes.jsonl, success.png, loss_*.png, cells/}\n");
    if (s.failed == 0) return 0;
    std::cerr << "difftop bench: " << s.failed << " of " << s.cells << " cells failed (their errors: the "
              << "\"Failed cells\" of " << options.out_dir << "/table.md and cells/<id>/result.json)\n";
    return kExitCellsFailed;
  };
  return c;
}

Command BenchCellCommand() {
  Command c;
  c.hidden = true;
  c.spec.name = "bench-cell";
  c.spec.summary = "internal: one job of `difftop bench` (a cell or a demonstration set)";
  c.spec.description =
      "Runs one job of a benchmark run from the spec the runner wrote into --out: --cell <id> reads\n"
      "<out>/cells/<id>/cell.yaml, trains and evaluates the cell and writes its result.json (a failure of "
      "the\n"
      "cell is recorded there, exit status 0); --demos <file> reads the demonstration spec beside "
      "<out>/<file>\n"
      "and records the file. `difftop bench` starts it; it is not meant to be run by hand.";
  c.spec.options = {
      {"out", "<dir>", "output directory of the benchmark run", "", true},
      {"cell", "<id>", "cell to run, e.g. lift_cube/state/bc/seed0", ""},
      {"demos", "<file>", "demonstration file to record, relative to --out", ""},
      ThreadsOption("1"),
      {"quiet", "", "no progress bars", ""},
  };
  c.run = [](const ParsedArgs& args) {
    ApplyThreads(args, 1);
    const std::string out = args.get("out");
    const bool progress = !args.flag("quiet");
    if (args.has("cell") == args.has("demos")) {
      throw ConfigError({"--cell"}, "give exactly one of --cell <id> and --demos <file>");
    }
    if (args.has("cell")) {
      const CellSpec spec = LoadYamlFile<CellSpec>(CellDir(out, args.get("cell")) + "/cell.yaml", "cell");
      const CellResult r = RunCell(out, spec, progress);
      std::cout << spec.id << ": " << EnumName(r.status) << (r.error.empty() ? "" : ": " + r.error) << "\n";
      return 0;
    }
    DemosSpec probe;
    probe.file = args.get("demos");
    if (!probe.file.ends_with(".h5")) throw ConfigError({"--demos"}, "must name an .h5 file");
    const DemosSpec spec = LoadYamlFile<DemosSpec>(DemosSpecPath(out, probe), "demos");
    RunDemosJob(out, spec, progress);
    return 0;
  };
  return c;
}

Command ReportCommand() {
  Command c;
  c.spec.name = "report";
  c.spec.summary = "rebuild the tables and plots of a benchmark results directory";
  c.spec.description =
      "Rebuilds table.md, table.csv, timing.md (from timing.json), success.png and the loss plots of a\n"
      "`difftop bench` output directory from its episodes.jsonl alone (plus, when present, cells.jsonl for\n"
      "failed cells, suite.yaml for the success definition and the checkpoint rule, and the cells' training\n"
      "logs). Nothing is re-run. The tables hold whatever cells have finished; it says how many have not.";
  c.spec.positionals = {"dir"};
  c.run = [](const ParsedArgs& args) {
    const std::string dir = args.positionals()[0];
    WriteReport(dir);
    std::cout << ReadFile(dir + "/table.md") << "\nwrote " << dir << "/table.md, " << dir
              << "/table.csv and the plots\n";
    if (const std::string cells = dir + "/cells.jsonl"; FileExists(cells)) {
      const std::vector<CellStatus> statuses = ReadCellStatuses(cells);
      const auto missing = std::count_if(statuses.begin(), statuses.end(),
                                         [](const CellStatus& s) { return s.status == CellState::kPending; });
      if (missing > 0) {
        std::cout << missing << " of " << statuses.size() << " cells have no result yet: the tables are partial "
                  << "(difftop bench --out " << dir << " --status)\n";
      }
    }
    return 0;
  };
  return c;
}

}  // namespace difftop
