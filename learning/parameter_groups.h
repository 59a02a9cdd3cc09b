#pragma once
/// Named parameter groups: the parts of a model that own parameters (an encoder, a network, a
/// denoiser), in the order of the model's flat parameter vector. They implement, once for every policy,
/// TrainableModel's flat parameter access and the networks' part of a checkpoint.
///
///   ParameterGroups groups;
///   groups.Add("encoder", encoder.get());   // anything with num_parameters(), parameters(),
///   groups.Add("head", &head);              // set_parameters(theta) and parameter_tensors()
///   nn::Vector<float> theta = groups.Get();             // [encoder; head]
///   groups.Set(theta, "BcPolicy");                      // std::invalid_argument on a size mismatch
///   groups.Write(&writer);                              // /networks/encoder, /networks/head
///   groups.Read(reader);                                // checks every tensor's name and shape
///   grad->segment(groups.offset("head"), groups.size("head")) += ...;
///
/// Tensor names: "<group>.<tensor>" (e.g. "head.0.weight"), offsets into the flat vector; the optimizer
/// state in checkpoints is named by them. A group with no parameters (e.g. DiffTOP's posterior without
/// a CVAE latent) takes no room in the flat vector and is neither written nor read.
///
/// Ownership: the groups point at parts owned by the model; the model must not be copied or moved
/// after adding them (LearnedPolicy is neither copyable nor movable).

#include <functional>
#include <string>
#include <vector>

#include "core/checkpoint.h"
#include "core/nn/layer.h"

namespace difftop {

class ParameterGroups {
 public:
  /// Appends `part` as group `name` (unique). `part` must outlive this object.
  template <class Part>
  void Add(std::string name, Part* part) {
    Group g;
    g.name = std::move(name);
    g.size = [part] { return part->num_parameters(); };
    g.get = [part](nn::Vector<float>* theta, nn::Index offset) {
      theta->segment(offset, part->num_parameters()) = part->parameters();
    };
    g.set = [part](const nn::Vector<float>& theta, nn::Index offset) {
      part->set_parameters(theta.segment(offset, part->num_parameters()));
    };
    g.tensors = [part] { return part->parameter_tensors(); };
    AddGroup(std::move(g));
  }

  int count() const { return static_cast<int>(groups_.size()); }
  const std::string& name(int i) const { return groups_.at(i).name; }
  /// The flat vector's size: the sum over the groups.
  nn::Index num_parameters() const;
  /// Offset and size of group `name` in the flat vector (std::out_of_range for an unknown name).
  nn::Index offset(const std::string& name) const;
  nn::Index size(const std::string& name) const;

  /// Every group's tensors, prefixed "<group>." and offset into the flat vector.
  std::vector<nn::ParameterTensor> tensors() const;
  nn::Vector<float> Get() const;
  /// std::invalid_argument starting with `who` unless theta has num_parameters() values.
  void Set(const nn::Vector<float>& theta, const std::string& who);

  /// /networks/<group> for every non-empty group.
  void Write(CheckpointWriter* writer) const;
  /// Reads every non-empty group from /networks/<group> (DataError naming the tensor on a missing
  /// network, a missing or extra tensor, or a shape mismatch).
  void Read(const CheckpointReader& reader);

 private:
  struct Group {
    std::string name;
    std::function<nn::Index()> size;
    std::function<void(nn::Vector<float>*, nn::Index)> get;
    std::function<void(const nn::Vector<float>&, nn::Index)> set;
    std::function<std::vector<nn::ParameterTensor>()> tensors;
  };
  void AddGroup(Group group);
  const Group& Find(const std::string& name, nn::Index* offset) const;

  std::vector<Group> groups_;
};

}  // namespace difftop
