#include "perception/encoder_registry.h"

#include <algorithm>
#include <stdexcept>

#include "core/errors.h"
#include "perception/encoders/image_encoder.h"
#include "perception/encoders/pointnet_encoder.h"
#include "perception/encoders/state_encoder.h"

namespace difftop {
namespace {

template <template <class> class E>
EncoderEntry Entry(EncoderKind kind, std::vector<std::string> modes, std::string auto_for) {
  EncoderEntry e;
  e.kind = kind;
  e.modes = std::move(modes);
  e.auto_for = std::move(auto_for);
  e.missing_input = [](const ObsDims& dims) { return E<float>::MissingInput(dims); };
  e.make_float = [](const EncoderConfig& c, const ObsDims& d, int n,
                    Rng* rng) -> std::unique_ptr<Encoder<float>> {
    return std::make_unique<E<float>>(c, d, n, rng);
  };
  e.make_double = [](const EncoderConfig& c, const ObsDims& d, int n,
                     Rng* rng) -> std::unique_ptr<Encoder<double>> {
    return std::make_unique<E<double>>(c, d, n, rng);
  };
  return e;
}

std::string Join(const std::vector<std::string>& v) {
  std::string s;
  for (const std::string& x : v) s += (s.empty() ? "" : ", ") + x;
  return s;
}

const EncoderEntry* AutoEntry(const std::string& mode) {
  for (const EncoderEntry& e : EncoderRegistry()) {
    if (e.auto_for == mode) return &e;
  }
  return nullptr;
}

bool Fits(const EncoderEntry& e, const std::string& mode, const ObsDims& dims) {
  return e.Supports(mode) && e.missing_input(dims).empty();
}

// "auto, image, state": the kinds that support `mode` and whose inputs `dims` carries.
std::string KindsFitting(const std::string& mode, const ObsDims& dims) {
  std::vector<std::string> names;
  for (const EncoderEntry& e : EncoderRegistry()) {
    if (Fits(e, mode, dims)) names.emplace_back(EnumName(e.kind));
  }
  std::sort(names.begin(), names.end());
  const EncoderEntry* default_entry = AutoEntry(mode);
  if (default_entry != nullptr && Fits(*default_entry, mode, dims)) names.insert(names.begin(), "auto");
  return names.empty() ? "none" : Join(names);
}

void CheckCameras(const EncoderConfig& config, const ObsDims& dims) {
  for (const std::string& name : config.cameras) {
    if (std::none_of(dims.cameras.begin(), dims.cameras.end(),
                     [&](const CameraDims& c) { return c.name == name; })) {
      std::vector<std::string> have;
      for (const CameraDims& c : dims.cameras) have.push_back(c.name);
      throw ConfigError(EncoderLocation(config), "encoder.cameras names '" + name +
                                                     "', which the data does not have (cameras: " +
                                                     (have.empty() ? "none" : Join(have)) + ")");
    }
  }
}

}  // namespace

bool EncoderEntry::Supports(const std::string& mode) const {
  return std::find(modes.begin(), modes.end(), mode) != modes.end();
}

const std::vector<EncoderEntry>& EncoderRegistry() {
  // Entry<Class>(kind, the observation modes it supports, the mode it is the default for ("" for none)).
  static const std::vector<EncoderEntry> registry = {
      Entry<StateEncoder>(EncoderKind::kState, {"state", "rgb", "pointcloud"}, "state"),
      Entry<ImageEncoder>(EncoderKind::kImage, {"rgb"}, "rgb"),
      Entry<PointNetEncoder>(EncoderKind::kPointNet, {"pointcloud"}, "pointcloud"),
  };
  return registry;
}

const EncoderEntry* FindEncoder(EncoderKind kind) {
  for (const EncoderEntry& e : EncoderRegistry()) {
    if (e.kind == kind) return &e;
  }
  return nullptr;
}

const std::vector<std::string>& EncoderObservationModes() {
  static const std::vector<std::string> modes = [] {
    std::vector<std::string> all;
    for (const EncoderEntry& e : EncoderRegistry()) {
      for (const std::string& m : e.modes) {
        if (std::find(all.begin(), all.end(), m) == all.end()) all.push_back(m);
      }
    }
    return all;
  }();
  return modes;
}

const EncoderEntry& ResolveEncoder(const EncoderConfig& config, const std::string& obs_mode,
                                   const ObsDims& dims) {
  const std::vector<std::string>& modes = EncoderObservationModes();
  if (std::find(modes.begin(), modes.end(), obs_mode) == modes.end()) {
    throw ConfigError(EncoderLocation(config),
                      "unknown observation mode '" + obs_mode + "' (valid: " + Join(modes) + ")");
  }
  const EncoderEntry* entry =
      config.kind == EncoderKind::kAuto ? AutoEntry(obs_mode) : FindEncoder(config.kind);
  if (entry == nullptr) {
    throw std::logic_error(std::string("encoder registry: no entry for encoder.kind '") +
                           EnumName(config.kind) + "' under observation mode '" + obs_mode +
                           "' (add one to EncoderRegistry())");
  }
  // "encoder.kind 'image'", or "encoder.kind 'auto' (image)" for the mode's default.
  const std::string kind =
      std::string("encoder.kind '") + EnumName(config.kind) + "'" +
      (config.kind == EncoderKind::kAuto ? std::string(" (") + EnumName(entry->kind) + ")" : "");
  const std::string fitting = " (encoders for this data: " + KindsFitting(obs_mode, dims) + ")";
  if (!entry->Supports(obs_mode)) {
    throw ConfigError(EncoderLocation(config),
                      kind + " does not support observation mode '" + obs_mode + "'" + fitting);
  }
  if (const std::string missing = entry->missing_input(dims); !missing.empty()) {
    throw ConfigError(EncoderLocation(config), kind + " needs " + missing + ", which this '" + obs_mode +
                                                   "' data does not carry" + fitting);
  }
  return *entry;
}

template <class T>
std::unique_ptr<Encoder<T>> MakeEncoder(const EncoderConfig& config, const std::string& obs_mode,
                                        const ObsDims& dims, int n_obs, Rng* rng) {
  CheckValid(config, "MakeEncoder");
  if (n_obs < 1) throw std::invalid_argument("MakeEncoder: n_obs must be >= 1");
  const EncoderEntry& entry = ResolveEncoder(config, obs_mode, dims);
  CheckCameras(config, dims);
  if constexpr (std::is_same_v<T, float>) {
    return entry.make_float(config, dims, n_obs, rng);
  } else {
    return entry.make_double(config, dims, n_obs, rng);
  }
}

template std::unique_ptr<Encoder<float>> MakeEncoder<float>(const EncoderConfig&, const std::string&,
                                                            const ObsDims&, int, Rng*);
template std::unique_ptr<Encoder<double>> MakeEncoder<double>(const EncoderConfig&, const std::string&,
                                                              const ObsDims&, int, Rng*);

}  // namespace difftop
