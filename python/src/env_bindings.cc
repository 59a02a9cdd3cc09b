// difftop._core.Env and difftop._core.VecEnv: the environments behind difftop.make and difftop.make_vec
// (python/difftop/envs.py adds the gymnasium API and the spaces). See python/src/bindings.h.
#include <pybind11/stl.h>

#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "envs/env.h"
#include "python/src/bindings.h"
#include "python/src/convert.h"
#include "python/src/env_workers.h"
#include "tasks/registry.h"

namespace difftop::python {
namespace {

struct EnvSettings {
  TaskConfig config;
  EnvOptions options;
};

EnvSettings MakeSettings(const std::string& task, const std::vector<std::string>& obs,
                         const std::vector<std::string>& overrides, bool keep_depth, int stop_after_success_steps) {
  EnvSettings s{LoadTaskConfig(task, overrides), {}};
  s.options.observations = obs;
  s.options.keep_depth = keep_depth;
  if (stop_after_success_steps < 0) {
    throw ConfigError({"stop_after_success_steps"}, "must be >= 0 (0: run the whole horizon)");
  }
  s.options.stop_after_success_steps = stop_after_success_steps;
  return s;
}

py::dict InfoToDict(const StepInfo& info, uint64_t seed) {
  py::dict d;
  d["seed"] = seed;
  d["step"] = info.step;
  d["success"] = info.success;
  d["success_once"] = info.success_once;
  d["metrics"] = info.metrics;
  d["failure"] = info.failure.empty() ? py::object(py::none()) : py::object(py::str(info.failure));
  d["end_reason"] = info.end_reason.empty() ? py::object(py::none()) : py::object(py::str(info.end_reason));
  return d;
}

py::dict ResetInfo(uint64_t seed) { return InfoToDict(StepInfo{}, seed); }

// gymnasium's split of `done`: terminated by the task (success held, a failure), truncated by the horizon.
bool Terminated(const StepResult& r) { return r.done && r.info.end_reason != "horizon"; }
bool Truncated(const StepResult& r) { return r.done && r.info.end_reason == "horizon"; }

// (key, shape, dtype, low, high) of every observation key, from the config and one observation.
py::list ObservationSpec(const TaskConfig& config, const EnvOptions& options, const Observation& probe) {
  const auto& modes = options.observations;
  auto has = [&](const char* m) { return std::find(modes.begin(), modes.end(), m) != modes.end(); };
  const double inf = std::numeric_limits<double>::infinity();
  py::list spec;
  auto add = [&](const std::string& key, std::vector<py::ssize_t> shape, const char* dtype, double lo, double hi) {
    spec.append(py::make_tuple(key, py::tuple(py::cast(shape)), dtype, lo, hi));
  };
  add("agent_pos", {probe.proprio.size()}, "float32", -inf, inf);
  if (has("state")) add("object", {probe.state.size()}, "float32", -inf, inf);
  for (const CameraImage& v : probe.images) {
    if (!v.rgb.empty()) add("rgb_" + v.name, {v.intrinsics.height, v.intrinsics.width, 3}, "uint8", 0, 255);
    if (!v.depth_m.empty()) add("depth_" + v.name, {v.intrinsics.height, v.intrinsics.width}, "float32", 0, inf);
  }
  if (has("pointcloud")) {
    const PointCloudConfig& pc = config.pointcloud;
    add("points", {pc.num_points > 0 ? pc.num_points : probe.points.cols(), pc.num_rows()}, "float32", -inf, inf);
  }
  return spec;
}

// One environment, stepped on the calling thread (the thread that created it, when it renders).
class PyEnv {
 public:
  PyEnv(const std::string& task, const std::vector<std::string>& obs, const std::vector<std::string>& overrides,
        bool keep_depth, int stop_after_success_steps) {
    EnvSettings s = MakeSettings(task, obs, overrides, keep_depth, stop_after_success_steps);
    env_ = std::make_unique<Env>(MakeTask(s.config), s.options);
    const Observation probe = env_->Reset(s.config.eval.seed_start);  // the shapes of every key
    spec_ = ObservationSpec(env_->config(), env_->options(), probe);
  }

  py::tuple Reset(uint64_t seed) {
    Observation obs;
    {
      py::gil_scoped_release release;
      obs = env_->Reset(seed);
    }
    needs_reset_ = false;
    return py::make_tuple(ObservationToDict(std::move(obs), env_->options().observations), ResetInfo(seed));
  }

  py::tuple Step(const py::handle& action) {
    if (needs_reset_) throw std::logic_error("Env.step before the first reset(seed=...)");
    const Eigen::VectorXf a = ToAction(action, env_->action_dim(), "Env.step(action)");
    StepResult r;
    {
      py::gil_scoped_release release;
      r = env_->Step(a);
    }
    return py::make_tuple(ObservationToDict(std::move(r.observation), env_->options().observations), r.reward,
                          Terminated(r), Truncated(r), InfoToDict(r.info, env_->seed()));
  }

  py::array Render(const std::string& camera) {
    if (needs_reset_) throw std::logic_error("Env.render before the first reset(seed=...)");
    std::vector<CameraImage> views;
    {
      py::gil_scoped_release release;
      views = env_->RenderAll();
    }
    for (CameraImage& v : views) {
      if (camera.empty() || v.name == camera) return RgbToArray(std::move(v));
    }
    std::string names;
    for (const CameraConfig& c : env_->config().cameras) names += (names.empty() ? "" : ", ") + c.name;
    throw ConfigError({env_->config().source_file}, "render: task '" + env_->config().name + "' has no camera '" +
                                                       camera + "' (its cameras: " + names + ")");
  }

  Env& env() { return *env_; }
  const py::list& spec() const { return spec_; }

 private:
  std::unique_ptr<Env> env_;
  py::list spec_;
  bool needs_reset_ = true;
};

// num_envs environments, each on its own thread (EnvWorker), stepped in parallel without the GIL.
class PyVecEnv {
 public:
  PyVecEnv(const std::string& task, int num_envs, const std::vector<std::string>& obs,
           const std::vector<std::string>& overrides, bool keep_depth, int stop_after_success_steps, bool autoreset)
      : autoreset_(autoreset) {
    if (num_envs < 1) throw ConfigError({"num_envs"}, "must be >= 1");
    settings_ = MakeSettings(task, obs, overrides, keep_depth, stop_after_success_steps);
    {
      py::gil_scoped_release release;
      for (int i = 0; i < num_envs; ++i) workers_.push_back(std::make_unique<EnvWorker>(settings_.config, settings_.options));
    }
    seeds_.assign(num_envs, 0);
  }

  int num_envs() const { return static_cast<int>(workers_.size()); }

  // Sub-environment i starts from seeds[i] (an int s: s + i).
  py::tuple Reset(const py::object& seeds) {
    const int n = num_envs();
    std::vector<uint64_t> s(n);
    if (py::isinstance<py::int_>(seeds)) {
      for (int i = 0; i < n; ++i) s[i] = seeds.cast<uint64_t>() + i;
    } else {
      s = seeds.cast<std::vector<uint64_t>>();
      if (static_cast<int>(s.size()) != n)
        throw py::value_error("VecEnv.reset: need " + std::to_string(n) + " seeds, got " + std::to_string(s.size()));
    }
    std::vector<Observation> obs(n);
    {
      py::gil_scoped_release release;
      for (int i = 0; i < n; ++i) workers_[i]->Post([&, i](Env& env) { obs[i] = env.Reset(s[i]); });
      WaitAll();
    }
    seeds_ = s;
    started_ = true;
    py::list infos;
    for (int i = 0; i < n; ++i) infos.append(ResetInfo(s[i]));
    return py::make_tuple(Stack(std::move(obs)), StackInfos(infos));
  }

  // actions: (num_envs, action_dim). With autoreset, a sub-environment whose episode ended is reset at
  // once with its seed + num_envs; its last observation and info go to info["final_observation"][i]
  // and info["final_info"][i] (None for the others).
  py::tuple Step(const py::handle& actions) {
    const int n = num_envs(), na = settings_.config.robot.action_dim();
    if (!started_) throw std::logic_error("VecEnv.step before the first reset(seed=...)");
    const auto a = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(actions);
    if (!a || a.ndim() != 2 || a.shape(0) != n || a.shape(1) != na) {
      throw py::value_error("VecEnv.step(actions): expected an array of shape (" + std::to_string(n) + ", " +
                            std::to_string(na) + "), got " + py::repr(actions).cast<std::string>());
    }
    std::vector<Eigen::VectorXf> act(n);
    for (int i = 0; i < n; ++i) act[i] = Eigen::Map<const Eigen::VectorXf>(a.data() + i * na, na);
    std::vector<StepResult> results(n);
    std::vector<std::optional<Observation>> reset_obs(n);
    std::vector<uint64_t> next_seeds = seeds_;
    {
      py::gil_scoped_release release;
      for (int i = 0; i < n; ++i) {
        workers_[i]->Post([&, i](Env& env) {
          results[i] = env.Step(act[i]);
          if (results[i].done && autoreset_) {
            next_seeds[i] = seeds_[i] + static_cast<uint64_t>(n);
            reset_obs[i] = env.Reset(next_seeds[i]);
          }
        });
      }
      WaitAll();
    }
    return Assemble(std::move(results), std::move(reset_obs), next_seeds);
  }

  py::list spec() {
    Observation probe;
    {
      py::gil_scoped_release release;
      workers_[0]->Post([&](Env& env) { probe = env.Reset(settings_.config.eval.seed_start); });
      WaitAll();
    }
    started_ = false;  // the probe moved sub-environment 0: reset before stepping
    return ObservationSpec(settings_.config, settings_.options, probe);
  }

  const TaskConfig& config() const { return settings_.config; }

 private:
  void WaitAll() {
    std::exception_ptr first;
    for (auto& w : workers_) {
      try {
        w->Wait();
      } catch (...) {
        if (!first) first = std::current_exception();
      }
    }
    if (first) std::rethrow_exception(first);
  }

  py::dict Stack(std::vector<Observation>&& obs) {
    std::vector<py::dict> dicts;
    for (Observation& o : obs) dicts.push_back(ObservationToDict(std::move(o), settings_.options.observations));
    py::dict out;
    const py::object stack = py::module_::import("numpy").attr("stack");
    for (const auto& [key, _] : dicts[0]) {
      py::list items;
      for (const py::dict& d : dicts) items.append(d[key]);
      out[key] = stack(items);
    }
    return out;
  }

  // Infos as gymnasium's vector envs give them: a dict of per-environment arrays (metrics by name).
  py::dict StackInfos(const py::list& infos) {
    const py::object array = py::module_::import("numpy").attr("array");
    py::dict out;
    for (const char* k : {"seed", "step", "success", "success_once"}) {
      py::list v;
      for (const py::handle& info : infos) v.append(info[py::str(k)]);
      out[k] = array(v);
    }
    for (const char* k : {"failure", "end_reason"}) {
      py::list v;
      for (const py::handle& info : infos) v.append(info[py::str(k)]);
      out[k] = v;
    }
    py::dict metrics;
    for (const std::string& m : settings_.config.metrics) {
      py::list v;
      for (const py::handle& info : infos) {
        const py::dict mi = info["metrics"].cast<py::dict>();
        v.append(mi.contains(m) ? mi[py::str(m)] : py::float_(std::nan("")));
      }
      metrics[py::str(m)] = array(v);
    }
    out["metrics"] = metrics;
    return out;
  }

  py::tuple Assemble(std::vector<StepResult>&& results, std::vector<std::optional<Observation>>&& reset_obs,
                     const std::vector<uint64_t>& next_seeds) {
    const int n = num_envs();
    const py::object array = py::module_::import("numpy").attr("array");
    std::vector<Observation> obs(n);
    py::list infos, rewards, terminated, truncated, final_obs, final_info;
    for (int i = 0; i < n; ++i) {
      StepResult& r = results[i];
      rewards.append(r.reward);
      terminated.append(Terminated(r));
      truncated.append(Truncated(r));
      infos.append(InfoToDict(r.info, seeds_[i]));
      if (reset_obs[i]) {
        final_obs.append(ObservationToDict(std::move(r.observation), settings_.options.observations));
        final_info.append(infos[i]);
        obs[i] = std::move(*reset_obs[i]);
      } else {
        final_obs.append(py::none());
        final_info.append(py::none());
        obs[i] = std::move(r.observation);
      }
    }
    seeds_ = next_seeds;
    py::dict info = StackInfos(infos);
    if (autoreset_) {
      info["final_observation"] = final_obs;
      info["final_info"] = final_info;
    }
    return py::make_tuple(Stack(std::move(obs)), array(rewards, "float64"), array(terminated, "bool"),
                          array(truncated, "bool"), info);
  }

  EnvSettings settings_;
  bool autoreset_;
  std::vector<std::unique_ptr<EnvWorker>> workers_;
  std::vector<uint64_t> seeds_;
  bool started_ = false;
};

py::dict TaskInfo(const TaskConfig& c) {
  py::dict d;
  d["name"] = c.name;
  d["action_dim"] = c.robot.action_dim();
  d["action_names"] = c.robot.actions;
  d["horizon_steps"] = c.horizon_steps;
  d["control_hz"] = c.control_hz;
  d["observations"] = c.observations;
  d["metrics"] = c.metrics;
  py::list cams;
  for (const CameraConfig& cam : c.cameras) cams.append(py::make_tuple(cam.name, cam.height, cam.width));
  d["cameras"] = cams;
  d["eval_seeds"] = py::make_tuple(c.eval.seed_start, c.eval.episodes);
  d["validation_seeds"] = py::make_tuple(c.validation.seed_start, c.validation.episodes);
  d["demo_seeds"] = py::make_tuple(c.demos.seed_start, c.demos.episodes);
  d["config_yaml"] = RecordedTaskYaml(c);
  return d;
}

}  // namespace

void BindEnvs(py::module_& m) {
  py::class_<PyEnv>(m, "Env", "One task environment (use difftop.make)")
      .def(py::init<const std::string&, const std::vector<std::string>&, const std::vector<std::string>&, bool, int>(),
           py::arg("task"), py::arg("obs"), py::arg("set"), py::arg("keep_depth"), py::arg("stop_after_success_steps"))
      .def("reset", &PyEnv::Reset, py::arg("seed"))
      .def("step", &PyEnv::Step, py::arg("action"))
      .def("render", &PyEnv::Render, py::arg("camera") = "")
      .def("observation_spec", &PyEnv::spec)
      .def("flat_state",
           [](PyEnv& e) {
             Eigen::VectorXd s = e.env().FlatState();
             const py::ssize_t n = s.size();
             return py::array_t<double>(n, s.data());
           })
      .def_property_readonly("task_info", [](PyEnv& e) { return TaskInfo(e.env().config()); })
      .def_property_readonly("action_dim", [](PyEnv& e) { return e.env().action_dim(); })
      .def_property_readonly("modes", [](PyEnv& e) { return e.env().options().observations; })
      .def_property_readonly("seed", [](PyEnv& e) { return e.env().seed(); })
      .def_property_readonly("steps", [](PyEnv& e) { return e.env().steps(); });

  py::class_<PyVecEnv>(m, "VecEnv", "num_envs environments on threads (use difftop.make_vec)")
      .def(py::init<const std::string&, int, const std::vector<std::string>&, const std::vector<std::string>&, bool,
                    int, bool>(),
           py::arg("task"), py::arg("num_envs"), py::arg("obs"), py::arg("set"), py::arg("keep_depth"),
           py::arg("stop_after_success_steps"), py::arg("autoreset"))
      .def("reset", &PyVecEnv::Reset, py::arg("seed"))
      .def("step", &PyVecEnv::Step, py::arg("actions"))
      .def("observation_spec", &PyVecEnv::spec)
      .def_property_readonly("num_envs", &PyVecEnv::num_envs)
      .def_property_readonly("task_info", [](PyVecEnv& e) { return TaskInfo(e.config()); });

  m.def("task_info",
        [](const std::string& task, const std::vector<std::string>& overrides) {
          return TaskInfo(LoadTaskConfig(task, overrides));
        },
        py::arg("task"), py::arg("set") = std::vector<std::string>{});
  m.def("tasks", &RegisteredTaskNames, "The registered task names (tasks/configs/*.yaml)");
}

}  // namespace difftop::python
