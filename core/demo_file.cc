#include "core/demo_file.h"

#include <algorithm>
#include <stdexcept>

#include "core/errors.h"

namespace difftop {
namespace {

std::string Join(const std::vector<std::string>& v) {
  std::string s;
  for (const std::string& x : v) s += (s.empty() ? "" : ",") + x;
  return s;
}

std::vector<std::string> Split(const std::string& s) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : s) {
    if (c == ',') {
      if (!cur.empty()) out.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  if (!cur.empty()) out.push_back(cur);
  return out;
}

h5::Shape WithSteps(int64_t steps, const h5::Shape& step_shape) {
  h5::Shape s = {steps};
  s.insert(s.end(), step_shape.begin(), step_shape.end());
  return s;
}

h5::Group DataGroup(const h5::File& f) {
  if (!f.HasGroup("data")) {
    throw DataError({f.file_path(), 0, 0}, "/data: missing group: this is not a difftop demonstration file "
                                           "(write one with `difftop demos`)");
  }
  h5::Group data = f.OpenGroup("data");
  if (!data.HasAttribute("format") || data.GetStringAttribute("format") != kDemoFormat) {
    throw DataError({f.file_path(), 0, 0}, "/data: attribute 'format' is not '" + std::string(kDemoFormat) +
                                               "': not a difftop demonstration file");
  }
  const int64_t version = data.GetIntAttribute("format_version");
  if (version != kDemoFormatVersion) {
    throw DataError({f.file_path(), 0, 0}, "/data: format_version " + std::to_string(version) +
                                               " is not supported (this build reads version " +
                                               std::to_string(kDemoFormatVersion) + "); re-record the demonstrations");
  }
  if (!data.HasAttribute("num_demos")) {
    throw DataError({f.file_path(), 0, 0}, "/data: attribute 'num_demos' missing: the file is incomplete (the "
                                           "recording was interrupted before it finished); re-record it");
  }
  return data;
}

// DataError when /data holds a demo_<k> group with k >= num_demos: the count is damaged (too small), and a
// reader trusting it would silently drop episodes.
void CheckNoDemosBeyondCount(const std::string& path, const h5::Group& data, int num_demos) {
  int groups = 0;
  for (const std::string& name : data.ListGroups()) groups += name.starts_with("demo_") ? 1 : 0;
  if (groups > num_demos) {
    throw DataError({path, 0, 0}, "/data: attribute 'num_demos' is " + std::to_string(num_demos) + ", but /data holds " +
                                      std::to_string(groups) + " demo_<k> groups: the file is damaged or was edited");
  }
}

}  // namespace

int64_t ObsArray::steps() const {
  const int64_t n = step_size();
  if (n == 0) return 0;
  return static_cast<int64_t>(is_uint8 ? u8.size() : f32.size()) / n;
}

void DemoEpisode::AppendObs(const std::string& key, const h5::Shape& step_shape, const float* data) {
  ObsArray& a = obs[key];
  if (a.step_shape.empty() && a.f32.empty()) a.step_shape = step_shape;
  if (a.step_shape != step_shape || a.is_uint8) throw std::invalid_argument("DemoEpisode: obs '" + key + "' changed shape");
  a.f32.insert(a.f32.end(), data, data + h5::NumElements(step_shape));
}

void DemoEpisode::AppendObs(const std::string& key, const h5::Shape& step_shape, const uint8_t* data) {
  ObsArray& a = obs[key];
  if (a.step_shape.empty() && a.u8.empty()) {
    a.step_shape = step_shape;
    a.is_uint8 = true;
  }
  if (a.step_shape != step_shape || !a.is_uint8) throw std::invalid_argument("DemoEpisode: obs '" + key + "' changed shape");
  a.u8.insert(a.u8.end(), data, data + h5::NumElements(step_shape));
}

DemoWriter::DemoWriter(const std::string& path, const std::string& task, const std::string& env_meta)
    : out_(path), file_(h5::File::CreateInMemory(path)) {
  h5::Group data = file_.CreateGroup("data");
  data.SetStringAttribute("format", kDemoFormat);
  data.SetIntAttribute("format_version", kDemoFormatVersion);
  data.SetStringAttribute("task", task);
  data.SetStringAttribute("env_meta", env_meta);
}

void DemoWriter::Write(const DemoEpisode& e) {
  const int64_t T = e.num_samples();
  if (T == 0) throw std::invalid_argument("DemoWriter::Write: empty episode");
  h5::Group g = file_.CreateGroup("data/demo_" + std::to_string(num_));
  g.SetIntAttribute("seed", static_cast<int64_t>(e.seed));
  g.SetIntAttribute("success", e.success ? 1 : 0);
  g.SetIntAttribute("num_samples", T);
  g.SetStringAttribute("mode", e.mode);
  g.Write<float>("actions", e.actions, {T, e.action_dim});
  g.Write<double>("states", e.states, {T, e.state_dim});
  g.Write<float>("rewards", e.rewards, {T});
  g.Write<uint8_t>("dones", e.dones, {T});
  std::vector<std::string> keys;
  for (const auto& [key, a] : e.obs) {
    keys.push_back(key);
    if (a.steps() != T) {
      throw std::invalid_argument("DemoWriter::Write: obs '" + key + "' has " + std::to_string(a.steps()) +
                                  " steps, actions have " + std::to_string(T));
    }
    const h5::Shape shape = WithSteps(T, a.step_shape);
    const bool big = a.step_size() >= 1024;
    const h5::WriteOptions options = big ? h5::WriteOptions::Gzip(4) : h5::WriteOptions{};
    if (a.is_uint8) {
      g.Write<uint8_t>("obs/" + key, a.u8, shape, options);
    } else {
      g.Write<float>("obs/" + key, a.f32, shape, options);
    }
  }
  if (num_ == 0) obs_keys_ = keys;
  ++num_;
  total_ += T;
}

void DemoWriter::SetCacheKey(const std::string& key) { file_.OpenGroup("data").SetStringAttribute("cache_key", key); }

void DemoWriter::Finish(int attempted, int dropped) {
  h5::Group data = file_.OpenGroup("data");
  data.SetIntAttribute("total", total_);
  data.SetIntAttribute("attempted", attempted);
  data.SetIntAttribute("dropped", dropped);
  data.SetStringAttribute("obs_keys", Join(obs_keys_));
  data.SetIntAttribute("num_demos", num_);  // written last: its presence marks a complete file
  out_.Write(file_.CloseToImage());
  out_.Commit();
}

DemoFileInfo ReadDemoFileInfo(const std::string& path) { return ReadDemoFileInfo(h5::File::Open(path), path); }

DemoFileInfo ReadDemoFileInfo(const h5::File& f, const std::string& path) {
  const h5::Group data = DataGroup(f);
  DemoFileInfo info;
  info.path = path;
  info.task = data.GetStringAttribute("task");
  info.env_meta = data.GetStringAttribute("env_meta");
  info.num_demos = static_cast<int>(data.GetIntAttribute("num_demos"));
  info.total = data.GetIntAttribute("total");
  info.attempted = static_cast<int>(data.GetIntAttribute("attempted"));
  info.dropped = static_cast<int>(data.GetIntAttribute("dropped"));
  info.obs_keys = Split(data.GetStringAttribute("obs_keys"));
  if (data.HasAttribute("cache_key")) info.cache_key = data.GetStringAttribute("cache_key");
  if (info.num_demos < 0) {
    throw DataError({path, 0, 0}, "/data: attribute 'num_demos' is " + std::to_string(info.num_demos) +
                                      ", expected >= 0: the file is damaged or was edited");
  }
  CheckNoDemosBeyondCount(path, data, info.num_demos);
  for (int k = 0; k < info.num_demos; ++k) {
    const std::string name = "demo_" + std::to_string(k);
    if (!data.HasGroup(name)) {
      throw DataError({path, 0, 0}, "/data/" + name + ": missing group (num_demos says " +
                                        std::to_string(info.num_demos) + "): the file is truncated or was edited");
    }
    const h5::Group g = data.OpenGroup(name);
    info.episodes.push_back({static_cast<uint64_t>(g.GetIntAttribute("seed")), g.GetIntAttribute("success") != 0,
                             g.GetIntAttribute("num_samples"), g.GetStringAttribute("mode")});
    if (k == 0) {
      for (const char* d : {"actions", "states", "rewards", "dones"}) info.datasets[d] = g.Info(d);
      for (const std::string& key : info.obs_keys) info.datasets["obs/" + key] = g.Info("obs/" + key);
    }
  }
  return info;
}

DemoEpisode ReadDemoEpisode(const std::string& path, int k, const std::vector<std::string>& obs_keys) {
  return ReadDemoEpisode(h5::File::Open(path), path, k, obs_keys);
}

DemoEpisode ReadDemoEpisode(const h5::File& f, const std::string& path, int k,
                            const std::vector<std::string>& obs_keys) {
  const h5::Group data = DataGroup(f);
  const int num = static_cast<int>(data.GetIntAttribute("num_demos"));
  if (k < 0 || k >= num) {
    throw DataError({path, 0, 0}, "/data/demo_" + std::to_string(k) + ": no such demonstration (the file has " +
                                      std::to_string(num) + ": demo_0 .. demo_" + std::to_string(num - 1) + ")");
  }
  const h5::Group g = data.OpenGroup("demo_" + std::to_string(k));
  DemoEpisode e;
  e.seed = static_cast<uint64_t>(g.GetIntAttribute("seed"));
  e.success = g.GetIntAttribute("success") != 0;
  e.mode = g.GetStringAttribute("mode");
  const int64_t T = g.GetIntAttribute("num_samples");
  h5::Array<float> actions = g.Read<float>("actions", {T, -1});
  e.action_dim = static_cast<int>(actions.shape[1]);
  e.actions = std::move(actions.data);
  h5::Array<double> states = g.Read<double>("states", {T, -1});
  e.state_dim = static_cast<int>(states.shape[1]);
  e.states = std::move(states.data);
  e.rewards = g.Read<float>("rewards", {T}).data;
  e.dones = g.Read<uint8_t>("dones", {T}).data;
  std::vector<std::string> keys = obs_keys;
  if (keys.empty()) keys = Split(data.GetStringAttribute("obs_keys"));
  for (const std::string& key : keys) {
    const std::string p = "obs/" + key;
    if (!g.HasDataset(p)) {
      throw DataError({path, 0, 0}, g.path() + "/" + p + ": missing dataset (the file has obs: " +
                                        data.GetStringAttribute("obs_keys") +
                                        "; record the demonstrations with the observation mode you need, "
                                        "e.g. difftop demos --obs state,rgb,pointcloud)");
    }
    const h5::DatasetInfo info = g.Info(p);
    if (info.shape.empty() || info.shape[0] != T) {
      throw DataError({path, 0, 0}, g.path() + "/" + p + ": has " + h5::ShapeToString(info.shape) +
                                        ", expected " + std::to_string(T) + " steps");
    }
    ObsArray a;  // after the check: a scalar dataset has no step dimension to drop
    a.step_shape.assign(info.shape.begin() + 1, info.shape.end());
    if (info.dtype == h5::DType::kUint8) {
      a.is_uint8 = true;
      a.u8 = g.Read<uint8_t>(p).data;
    } else {
      a.f32 = g.Read<float>(p).data;
    }
    e.obs[key] = std::move(a);
  }
  return e;
}

DemoFileInfo VerifyDemoFile(const std::string& path) {
  const h5::File file = h5::File::Open(path);
  DemoFileInfo info = ReadDemoFileInfo(file, path);
  for (int k = 0; k < info.num_demos; ++k) {
    const DemoEpisode e = ReadDemoEpisode(file, path, k);
    if (e.num_samples() != info.episodes[k].num_samples) {
      throw DataError({path, 0, 0}, "/data/demo_" + std::to_string(k) + ": holds " + std::to_string(e.num_samples()) +
                                        " samples, its attribute num_samples says " +
                                        std::to_string(info.episodes[k].num_samples));
    }
  }
  return info;
}

}  // namespace difftop
