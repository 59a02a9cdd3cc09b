#include "envs/task.h"

#include <stdexcept>

namespace difftop {

std::vector<double> Task::Sample(const std::string& name, Rng* rng) const {
  const RangeConfig& r = range(name);
  std::vector<double> out(r.low.size());
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = rng->Uniform(r.low[i], r.high[i]);
  return out;
}

const ObjectConfig& Task::object(const std::string& name) const {
  const ObjectConfig* o = config_.FindObject(name);
  if (o == nullptr) throw std::out_of_range("task '" + config_.name + "' has no object '" + name + "'");
  return *o;
}

}  // namespace difftop
