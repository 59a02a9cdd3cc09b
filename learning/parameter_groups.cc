#include "learning/parameter_groups.h"

#include <stdexcept>

namespace difftop {

void ParameterGroups::AddGroup(Group group) {
  for (const Group& g : groups_) {
    if (g.name == group.name) throw std::invalid_argument("ParameterGroups: group '" + group.name + "' added twice");
  }
  groups_.push_back(std::move(group));
}

nn::Index ParameterGroups::num_parameters() const {
  nn::Index n = 0;
  for (const Group& g : groups_) n += g.size();
  return n;
}

const ParameterGroups::Group& ParameterGroups::Find(const std::string& name, nn::Index* offset) const {
  nn::Index off = 0;
  for (const Group& g : groups_) {
    if (g.name == name) {
      *offset = off;
      return g;
    }
    off += g.size();
  }
  std::string names;
  for (const Group& g : groups_) names += (names.empty() ? "" : ", ") + g.name;
  throw std::out_of_range("ParameterGroups: no group '" + name + "' (groups: " + names + ")");
}

nn::Index ParameterGroups::offset(const std::string& name) const {
  nn::Index off = 0;
  Find(name, &off);
  return off;
}

nn::Index ParameterGroups::size(const std::string& name) const {
  nn::Index off = 0;
  return Find(name, &off).size();
}

std::vector<nn::ParameterTensor> ParameterGroups::tensors() const {
  std::vector<nn::ParameterTensor> out;
  nn::Index off = 0;
  for (const Group& g : groups_) {
    for (nn::ParameterTensor& t : nn::PrefixedTensors(g.name, g.tensors(), off)) out.push_back(std::move(t));
    off += g.size();
  }
  return out;
}

nn::Vector<float> ParameterGroups::Get() const {
  nn::Vector<float> theta(num_parameters());
  nn::Index off = 0;
  for (const Group& g : groups_) {
    g.get(&theta, off);
    off += g.size();
  }
  return theta;
}

void ParameterGroups::Set(const nn::Vector<float>& theta, const std::string& who) {
  if (theta.size() != num_parameters()) {
    throw std::invalid_argument(who + ": expected " + std::to_string(num_parameters()) + " values, got " +
                                std::to_string(theta.size()));
  }
  nn::Index off = 0;
  for (const Group& g : groups_) {
    const nn::Index n = g.size();
    if (n > 0) g.set(theta, off);
    off += n;
  }
}

void ParameterGroups::Write(CheckpointWriter* writer) const {
  nn::Vector<float> theta = Get();
  nn::Index off = 0;
  for (const Group& g : groups_) {
    const nn::Index n = g.size();
    if (n > 0) {
      std::vector<nn::ParameterTensor> t = g.tensors();
      const nn::Vector<float> part = theta.segment(off, n);
      writer->WriteParameters(g.name, t, part);
    }
    off += n;
  }
}

void ParameterGroups::Read(const CheckpointReader& reader) {
  for (const Group& g : groups_) {
    if (g.size() == 0) continue;
    nn::Vector<float> flat;
    reader.ReadParameters(g.name, g.tensors(), &flat);
    g.set(flat, 0);
  }
}

}  // namespace difftop
