#include "apps/rl_cell.h"

#include <chrono>
#include <cmath>

#include "apps/commands.h"
#include "core/errors.h"
#include "core/format.h"
#include "core/json_io.h"
#include "core/parallel.h"
#include "core/paths.h"
#include "rl/online_loop.h"

namespace difftop {
namespace {

using Clock = std::chrono::steady_clock;

// eval.json's episodes as the runner's records.
std::vector<EpisodeRecord> EpisodesOfEval(const CellSpec& spec, const Json& eval) {
  std::vector<EpisodeRecord> episodes;
  const double ms = NumberOrNaN(eval.at("ms_per_action"));
  for (const Json& e : eval.at("episodes")) {
    EpisodeRecord r;
    r.task = spec.task;
    r.policy = spec.policy_kind;
    r.obs = spec.obs;
    r.seed = e.at("seed").get<uint64_t>();
    r.success_once = e.at("success_once").get<bool>();
    r.success_at_end = e.at("success_at_end").get<bool>();
    r.metrics["return"] = e.at("return").get<double>();
    r.steps = e.at("length").get<int>();
    r.ms_per_action = std::isfinite(ms) ? ms : 0.0;
    episodes.push_back(std::move(r));
  }
  return episodes;
}

// The train summary from the run's log: environment steps, first and last model loss, the loop's wall time.
void SummarizeLog(const std::string& run_dir, CellResult* r) {
  r->train.first_loss = r->train.final_train_loss = r->train.final_val_loss = kNaN;
  for (const Json& line : ReadJsonLines(RlLogPath(run_dir))) {
    r->train.steps = line.at("env_step").get<int64_t>();
    r->train_s = NumberOrNaN(line.at("wall_s"));
    if (!line.contains("model_loss") || line.at("model_loss").is_null()) continue;
    const double loss = NumberOrNaN(line.at("model_loss"));
    if (!std::isfinite(r->train.first_loss)) r->train.first_loss = loss;
    r->train.final_train_loss = loss;
  }
}

}  // namespace

std::string RlEvalPath(const std::string& run_dir) { return run_dir + "/eval.json"; }

std::string RlRunDir(const std::string& out_dir, const std::string& cell_id) {
  return CellDir(out_dir, cell_id) + "/checkpoint";
}

std::vector<std::string> RlCellArgs(const std::string& out_dir, const CellSpec& spec, int threads,
                                    bool resume, bool progress) {
  DIFFTOP_CHECK_MSG(spec.is_rl() && spec.steps.has_value(), "RlCellArgs: " + spec.id + " is not an RL cell");
  std::vector<std::string> args = {"--task",
                                   spec.task_path,
                                   "--agent",
                                   spec.policy_kind,
                                   "--obs",
                                   spec.obs,
                                   "--steps",
                                   std::to_string(*spec.steps),
                                   "--seed",
                                   std::to_string(spec.train_seed),
                                   "--config",
                                   spec.policy_config,
                                   "--out",
                                   RlRunDir(out_dir, spec.id),
                                   "--threads",
                                   std::to_string(threads),
                                   "--final-eval-episodes",
                                   std::to_string(spec.eval_episodes)};
  for (const std::string& o : spec.set) {
    args.push_back("--set");
    args.push_back(o);
  }
  if (resume) args.push_back("--resume");
  if (!progress) args.push_back("--quiet");
  return args;
}

CellResult RunRlCell(const std::string& out_dir, const CellSpec& spec, bool progress) {
  const Clock::time_point start = Clock::now();
  CellResult r = UnrunCellResult(spec, "");
  const std::string dir = CellDir(out_dir, spec.id), run = RlRunDir(out_dir, spec.id);
  MakeDirs(dir);
  std::string stage = "setup";
  try {
    // The task's test seeds are the only ones a table reports (docs/protocol.md rule 1): the final
    // evaluation uses the first eval_episodes of them (the planner checked the count).
    const bool resume = FileExists(RlCheckpointPath(run));
    const Command rl = RlCommand();
    const ParsedArgs args = ParseArgs(rl.spec, RlCellArgs(out_dir, spec, ComputeThreads(), resume, progress));
    stage = "training";
    if (rl.run(args) != 0) throw std::runtime_error("difftop rl ended with a non-zero status");
    stage = "evaluation";
    const Json eval = ReadJsonFile(RlEvalPath(run));
    r.episodes = EpisodesOfEval(spec, eval);
    r.eval_s = NumberOrNaN(eval.at("eval_s"));
    SummarizeLog(run, &r);
    r.status = CellState::kOk;
  } catch (const std::exception& e) {
    r.status = CellState::kFailed;
    r.error = stage + ": " + e.what();
  }
  r.total_s = std::chrono::duration<double>(Clock::now() - start).count();
  WriteCellResult(dir + "/result.json", r);
  return r;
}

}  // namespace difftop
