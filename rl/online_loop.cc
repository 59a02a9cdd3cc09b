#include "rl/online_loop.h"

#include <chrono>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include "core/atomic_file.h"
#include "core/errors.h"
#include "core/format.h"
#include "core/h5.h"
#include "core/paths.h"

namespace difftop {
namespace {

double Seconds(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

void AppendObservation(const Observation& obs, const ObsDims& dims, std::vector<Observation>* frames) {
  (void)dims;
  frames->push_back(obs);
}

// The episode's observations as one ObsBatch (one sample per frame).
ObsBatch StackFrames(const std::vector<Observation>& frames, const ObsDims& dims) {
  ObsBatch batch;
  batch.Resize(dims, static_cast<int>(frames.size()), 1);
  for (std::size_t i = 0; i < frames.size(); ++i)
    SetObsFrame(frames[i], dims, static_cast<int>(i), 0, &batch);
  return batch;
}

// Removes the buffer_<step>.h5 files of `out_dir` other than `keep`.
void RemoveOtherBuffers(const std::string& out_dir, const std::string& keep) {
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator(out_dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.starts_with("buffer_") && name.ends_with(".h5") && entry.path().string() != keep) {
      std::filesystem::remove(entry.path(), ec);
    }
  }
}

std::string JoinLines(const std::vector<std::string>& lines) {
  std::string s;
  for (const std::string& l : lines) s += l + "\n";
  return s;
}

}  // namespace

EvalResult EvaluateAgent(RlEnv* env, RlAgent* agent, const std::function<uint64_t(int64_t)>& eval_seed,
                         int episodes, int action_repeat, int64_t env_step, uint64_t seed) {
  EvalResult result;
  result.episodes = episodes;
  if (episodes <= 0) return result;
  for (int j = 0; j < episodes; ++j) {
    Observation obs = env->Reset(eval_seed(j));
    bool done = false, success = false, success_once = false;
    uint64_t t = 0;
    while (!done) {
      // Keyed by the environment step of the evaluation, the episode and its step (no round counter: the
      // extra evaluation at the end of a stopped run changes nothing after a resume).
      Rng rng = StreamRng(seed, "eval", Mix64(static_cast<uint64_t>(env_step)) ^ (j * 1000003u + t));
      const Eigen::VectorXf a = agent->Act(obs, env_step, t == 0, /*eval=*/true, &rng);
      ++t;
      for (int k = 0; k < action_repeat && !done; ++k) {
        RlStep step = env->Step(a);
        result.mean_return += step.reward;
        done = step.done;
        success = step.success;
        success_once = success_once || success;
        obs = std::move(step.observation);
      }
    }
    result.success += success ? 1.0 : 0.0;
    result.success_once += success_once ? 1.0 : 0.0;
  }
  result.mean_return /= episodes;
  result.success /= episodes;
  result.success_once /= episodes;
  return result;
}

std::string RlCheckpointPath(const std::string& out_dir) { return out_dir + "/checkpoint.h5"; }
std::string RlBufferPath(const std::string& out_dir, int64_t env_step) {
  return out_dir + "/buffer_" + std::to_string(env_step) + ".h5";
}
std::string RlLogPath(const std::string& out_dir) { return out_dir + "/train_log.jsonl"; }

Rng StreamRng(uint64_t seed, const std::string& purpose, uint64_t index) {
  return Rng(seed).Fork(HashString(purpose) ^ Mix64(index + 1));
}

OnlineLoop::OnlineLoop(RlEnv* env, RlAgent* agent, const LoopConfig& config, LoopOptions options)
    : env_(env),
      agent_(agent),
      config_(config),
      options_(std::move(options)),
      buffer_(
          env->dims(), env->action_dim(),
          config.buffer_capacity > 0 ? config.buffer_capacity : std::max<int64_t>(1, options_.total_steps),
          agent->replay_sampling()) {
  CheckValid(config_, "OnlineLoop");
  if (options_.total_steps < 1) throw std::invalid_argument("OnlineLoop: total_steps must be >= 1");
  if (!options_.train_seed || !options_.eval_seed)
    throw std::invalid_argument("OnlineLoop: seed functions missing");
  if (options_.out_dir.empty()) throw std::invalid_argument("OnlineLoop: out_dir is empty");
}

bool OnlineLoop::Passed(int64_t every, int64_t before) const {
  return every > 0 && before / every != counters_.env_step / every;
}

RlEpisode OnlineLoop::RunTrainingEpisode(Json* line) {
  const ObsDims dims = env_->dims();
  std::vector<Observation> frames;
  std::vector<Eigen::VectorXf> actions;
  std::vector<float> rewards;
  Observation obs = env_->Reset(options_.train_seed(counters_.episode));
  AppendObservation(obs, dims, &frames);
  bool done = false, success = false, success_once = false;
  double episode_return = 0.0, act_s = 0.0;
  int planned = 0;
  while (!done) {
    Rng rng = StreamRng(options_.seed, "act", static_cast<uint64_t>(counters_.env_step));
    Eigen::VectorXf a(env_->action_dim());
    if (counters_.env_step < config_.seed_steps) {
      for (int i = 0; i < a.size(); ++i) a(i) = static_cast<float>(rng.Uniform(-1.0, 1.0));
    } else {
      const auto t0 = std::chrono::steady_clock::now();
      a = agent_->Act(obs, counters_.env_step, actions.empty(), /*eval=*/false, &rng);
      act_s += Seconds(t0);
      ++planned;
    }
    double reward = 0.0;
    for (int k = 0; k < config_.action_repeat && !done; ++k) {
      RlStep step = env_->Step(a);
      reward += step.reward;
      done = step.done;
      success = step.success;
      success_once = success_once || success;
      obs = std::move(step.observation);
      ++counters_.env_step;
    }
    actions.push_back(a);
    rewards.push_back(static_cast<float>(reward));
    episode_return += reward;
    AppendObservation(obs, dims, &frames);
  }
  RlEpisode episode;
  episode.obs = StackFrames(frames, dims);
  episode.actions.resize(env_->action_dim(), static_cast<Eigen::Index>(actions.size()));
  for (std::size_t t = 0; t < actions.size(); ++t)
    episode.actions.col(static_cast<Eigen::Index>(t)) = actions[t];
  episode.rewards =
      Eigen::Map<const Eigen::VectorXf>(rewards.data(), static_cast<Eigen::Index>(rewards.size()));
  (*line)["return"] = episode_return;
  (*line)["success"] = success ? 1 : 0;
  (*line)["success_once"] = success_once ? 1 : 0;
  (*line)["length"] = static_cast<int64_t>(actions.size());
  if (planned > 0) (*line)["act_ms"] = 1e3 * act_s / planned;
  return episode;
}

void OnlineLoop::UpdateAgent(int new_transitions, Json* line) {
  if (counters_.env_step < config_.seed_steps) return;
  // Pretraining at the first update round: as many updates as the buffer holds transitions.
  const int64_t n = agent_->updates() == 0 ? buffer_.num_steps() : new_transitions;
  RlUpdateInfo info;
  const auto t0 = std::chrono::steady_clock::now();
  for (int64_t i = 0; i < n; ++i) {
    Rng rng = StreamRng(options_.seed, "update", static_cast<uint64_t>(agent_->updates()));
    info = agent_->Update(&buffer_, counters_.env_step, &rng);
  }
  if (n > 0) {
    (*line)["model_loss"] = info.model_loss;
    (*line)["pi_loss"] = info.pi_loss;
    (*line)["grad_norm"] = info.grad_norm;
    if (info.has_pg) {
      (*line)["pg_loss"] = info.pg_loss;
      (*line)["pg_failures"] = info.pg_solver_failures;
    }
    (*line)["update_ms"] = 1e3 * Seconds(t0) / static_cast<double>(n);
  }
}

void OnlineLoop::Evaluate(Json* line) {
  if (config_.eval_episodes == 0) return;
  const EvalResult r = EvaluateAgent(env_, agent_, options_.eval_seed, config_.eval_episodes,
                                     config_.action_repeat, counters_.env_step, options_.seed);
  last_eval_return_ = r.mean_return;
  last_eval_success_ = r.success;
  (*line)["eval_return"] = r.mean_return;
  (*line)["eval_success"] = r.success;
  (*line)["eval_success_once"] = r.success_once;
}

void OnlineLoop::SaveCheckpoint(double wall_s) const {
  // The buffer goes to a file of its own step, which the checkpoint names; the previous buffer file is
  // removed only once the new checkpoint is in place, so a run killed at any moment resumes.
  const std::string buffer_path = RlBufferPath(options_.out_dir, counters_.env_step);
  {
    h5::File file = h5::File::CreateInMemory(buffer_path);
    buffer_.Save(file.CreateGroup("buffer"));
    WriteFileAtomic(buffer_path, file.CloseToImage());
  }
  CheckpointWriter w(RlCheckpointPath(options_.out_dir));
  agent_->Save(&w);
  w.SetMetadata("loop_env_step", std::to_string(counters_.env_step));
  w.SetMetadata("loop_episode", std::to_string(counters_.episode));
  w.SetMetadata("loop_wall_s", FormatShortest(wall_s));
  w.SetMetadata("loop_seed", std::to_string(options_.seed));
  w.SetMetadata("buffer_steps", std::to_string(buffer_.num_steps()));
  w.SetMetadata("buffer_file", buffer_path.substr(buffer_path.find_last_of('/') + 1));
  w.SetMetadata("train_log", JoinLines(log_lines_));
  w.Commit();
  RemoveOtherBuffers(options_.out_dir, buffer_path);
}

void OnlineLoop::Resume() {
  const std::string path = RlCheckpointPath(options_.out_dir);
  if (!FileExists(path)) {
    throw ConfigError({"--resume"},
                      "no checkpoint to resume from: " + path + " does not exist (run without --resume)");
  }
  CheckpointReader r(path);
  if (std::stoull(r.GetMetadata("loop_seed")) != options_.seed) {
    throw ConfigError({"--resume"}, path + " was written by a run with seed " + r.GetMetadata("loop_seed") +
                                        "; resume with that --seed");
  }
  agent_->Load(r);
  counters_.env_step = std::stoll(r.GetMetadata("loop_env_step"));
  counters_.episode = std::stoll(r.GetMetadata("loop_episode"));
  counters_.wall_offset_s = std::stod(r.GetMetadata("loop_wall_s"));
  const std::string buffer_path = options_.out_dir + "/" + r.GetMetadata("buffer_file");
  const h5::File file = h5::File::Open(buffer_path);
  buffer_.Load(file.OpenGroup("buffer"));
  if (std::to_string(buffer_.num_steps()) != r.GetMetadata("buffer_steps")) {
    throw DataError({buffer_path}, "holds " + std::to_string(buffer_.num_steps()) +
                                       " transitions, the checkpoint expects " +
                                       r.GetMetadata("buffer_steps") +
                                       " (the two files are from different moments of the run)");
  }
  log_lines_.clear();
  const std::string log = r.GetMetadata("train_log");
  for (std::size_t start = 0, end; (end = log.find('\n', start)) != std::string::npos; start = end + 1) {
    log_lines_.push_back(log.substr(start, end - start));
  }
  WriteFileAtomic(RlLogPath(options_.out_dir), JoinLines(log_lines_));
}

LoopSummary OnlineLoop::Run() {
  LoopSummary summary;
  MakeDirs(options_.out_dir);
  if (options_.resume) {
    Resume();
    summary.resumed = true;
    summary.resumed_from_step = counters_.env_step;
  } else {
    WriteFileAtomic(RlLogPath(options_.out_dir), "");
  }
  const auto start = std::chrono::steady_clock::now();
  std::ofstream log(RlLogPath(options_.out_dir), std::ios::app);
  while (counters_.env_step < options_.total_steps) {
    const int64_t before = counters_.env_step;
    Json line = Json::object();
    RlEpisode episode = RunTrainingEpisode(&line);
    const int transitions = episode.length();
    if (RlUpdateInfo pg; agent_->EndEpisode(episode, counters_.env_step, &pg)) {
      line["episode_pg_loss"] = pg.pg_loss;
      line["episode_pg_failures"] = pg.pg_solver_failures;
      line["episode_pg_grad_norm"] = pg.grad_norm;
    }
    buffer_.Add(std::move(episode));
    UpdateAgent(transitions, &line);
    const bool last = counters_.env_step >= options_.total_steps;
    if (Passed(config_.eval_every, before) || last) Evaluate(&line);
    line["env_step"] = counters_.env_step;
    line["episode"] = counters_.episode;
    line["updates"] = agent_->updates();
    line["wall_s"] = counters_.wall_offset_s + Seconds(start);
    ++counters_.episode;
    log_lines_.push_back(DumpJson(line));
    log << log_lines_.back() << "\n" << std::flush;
    if (options_.on_episode) options_.on_episode(line);
    if (Passed(config_.checkpoint_every, before) || last)
      SaveCheckpoint(counters_.wall_offset_s + Seconds(start));
  }
  summary.env_steps = counters_.env_step;
  summary.episodes = counters_.episode;
  summary.updates = agent_->updates();
  summary.wall_s = counters_.wall_offset_s + Seconds(start);
  summary.final_eval_return = last_eval_return_;
  summary.final_eval_success = last_eval_success_;
  return summary;
}

}  // namespace difftop
