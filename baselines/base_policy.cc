#include "baselines/base_policy.h"

#include <filesystem>

#include "baselines/bc.h"
#include "baselines/bc_rnn.h"
#include "baselines/policy_checkpoint.h"
#include "core/checkpoint.h"
#include "core/errors.h"

namespace difftop {

std::vector<std::string> BasePolicyKinds() { return {"bc", "bc_rnn"}; }

std::unique_ptr<ChunkedPolicy> LoadBasePolicy(const std::string& dir) {
  const std::string path = CheckpointPath(dir);
  const PolicyMetadata meta = ReadPolicyMetadata(CheckpointReader(path));
  if (meta.policy_kind == "bc") return BcPolicy::Load(dir);
  if (meta.policy_kind == "bc_rnn") return BcRnnPolicy::Load(dir);
  std::string kinds;
  for (const std::string& k : BasePolicyKinds()) kinds += (kinds.empty() ? "" : ", ") + k;
  throw DataError({path, 0, 0}, "/metadata/policy_kind: a '" + meta.policy_kind +
                                    "' policy cannot serve as a base policy (base policies: " + kinds + ")");
}

void CopyCheckpointDir(const std::string& from, const std::string& to) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::remove_all(to, ec);
  fs::create_directories(to, ec);
  if (ec) throw ConfigError({to, 0, 0}, "cannot create directory: " + ec.message());
  for (const auto& entry : fs::directory_iterator(from, ec)) {
    if (!entry.is_regular_file()) continue;
    fs::copy_file(entry.path(), fs::path(to) / entry.path().filename(), fs::copy_options::overwrite_existing, ec);
    if (ec) throw ConfigError({to, 0, 0}, "cannot copy " + entry.path().string() + ": " + ec.message());
  }
  if (ec) throw DataError({from, 0, 0}, "cannot read the checkpoint directory: " + ec.message());
}

}  // namespace difftop
