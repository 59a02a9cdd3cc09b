#include "learning/policy_checkpoint.h"

#include <charconv>

#include "core/errors.h"
#include "core/yaml_io.h"

namespace difftop {

std::string CheckpointPath(const std::string& dir) { return dir + "/checkpoint.h5"; }

void WritePolicyMetadata(const PolicyMetadata& m, CheckpointWriter* w) {
  w->SetMetadata("policy_kind", m.policy_kind);
  w->SetMetadata("observation_mode", m.observation_mode);
  w->SetMetadata("config_yaml", m.policy_config_yaml);
  w->SetMetadata("task_name", m.task_name);
  w->SetMetadata("task_config_yaml", m.task_config_yaml);
  w->SetMetadata("obs_dims_yaml", ToYaml(m.obs_dims));
  w->SetMetadata("action_dim", std::to_string(m.action_dim));
  std::string seeds;
  for (uint64_t s : m.train_seeds) {
    if (!seeds.empty()) seeds += ',';
    seeds += std::to_string(s);
  }
  w->SetMetadata("train_seeds", seeds);
  w->SetMetadata("demos_path", m.demos_path);
}

PolicyMetadata ReadPolicyMetadata(const CheckpointReader& r) {
  PolicyMetadata m;
  m.policy_kind = r.GetMetadata("policy_kind");
  m.observation_mode = r.GetMetadata("observation_mode");
  m.policy_config_yaml = r.GetMetadata("config_yaml");
  m.task_name = r.GetMetadata("task_name");
  m.task_config_yaml = r.GetMetadata("task_config_yaml");
  m.obs_dims = LoadYamlString<ObsDims>(r.GetMetadata("obs_dims_yaml"), r.path() + ":/metadata/obs_dims_yaml",
                                       "obs_dims");
  auto bad = [&](const std::string& key, const std::string& value) {
    return DataError({r.path(), 0, 0},
                     "/metadata/" + key + ": '" + value + "' is not a valid value (a damaged checkpoint?)");
  };
  const std::string na = r.GetMetadata("action_dim");
  if (std::from_chars(na.data(), na.data() + na.size(), m.action_dim).ec != std::errc() || m.action_dim < 1) {
    throw bad("action_dim", na);
  }
  const std::string seeds = r.GetMetadata("train_seeds");
  std::size_t start = 0;
  while (start < seeds.size()) {
    std::size_t end = seeds.find(',', start);
    if (end == std::string::npos) end = seeds.size();
    uint64_t s = 0;
    const auto res = std::from_chars(seeds.data() + start, seeds.data() + end, s);
    if (res.ec != std::errc() || res.ptr != seeds.data() + end) throw bad("train_seeds", seeds);
    m.train_seeds.push_back(s);
    start = end + 1;
  }
  m.demos_path = r.GetMetadata("demos_path");
  return m;
}

PolicyMetadata MakePolicyMetadata(const std::string& kind, const std::string& config_yaml,
                                  const std::string& obs_mode, const DemoDataset& data,
                                  const std::string& task_name, const std::string& task_config_yaml) {
  PolicyMetadata m;
  m.policy_kind = kind;
  m.observation_mode = obs_mode;
  m.policy_config_yaml = config_yaml;
  m.task_name = task_name;
  m.task_config_yaml = task_config_yaml;
  m.obs_dims = data.dims();
  m.action_dim = data.action_dim();
  for (int e = 0; e < data.num_episodes(); ++e) m.train_seeds.push_back(data.episode_seed(e));
  m.demos_path = data.path();
  return m;
}

PolicyMetadata ReadPolicyMetadataOfKind(const CheckpointReader& reader, const std::string& kind) {
  PolicyMetadata m = ReadPolicyMetadata(reader);
  if (m.policy_kind != kind) {
    throw DataError({reader.path(), 0, 0}, "/metadata/policy_kind: the checkpoint holds a '" + m.policy_kind +
                                               "' policy, not '" + kind + "' (load it with LoadPolicy)");
  }
  return m;
}

void WriteObsNormalizers(const ObsNormalizers& normalizers, int action_dim, CheckpointWriter* writer) {
  writer->WriteNormalizer("proprio", normalizers.proprio);
  if (normalizers.state.dim() > 0) writer->WriteNormalizer("state", normalizers.state);
  writer->WriteNormalizer("action", nn::Normalizer::Identity(action_dim));
}

ObsNormalizers ReadObsNormalizers(const CheckpointReader& reader, const ObsDims& dims) {
  ObsNormalizers n;
  n.proprio = reader.ReadNormalizer("proprio");
  if (dims.state_dim > 0) n.state = reader.ReadNormalizer("state");
  return n;
}

}  // namespace difftop
