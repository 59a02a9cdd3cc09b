#pragma once
/// The explicit encoder registry (no static self-registration) and the factory every policy uses.
///
/// One entry per encoder kind (perception/encoder_registry.cc), e.g.
///   Entry<StateEncoder>(EncoderKind::kState, {"state", "rgb", "pointcloud"}, "state"),
/// says which observation modes the encoder supports and for which mode (the last argument; "" for
/// none) it is the default of kind: auto.
/// Whether a supported mode's data really carries what the encoder reads is decided from the ObsDims
/// (the encoder's MissingInput): the state MLP under rgb, for instance, needs data that also carries
/// privileged state. Adding an encoder: docs/adding_an_encoder.md; every entry is covered by the
/// contract test (tests/perception/encoder_registry_test.cc).
///
/// Errors (ConfigError located at the encoder map of the config, "encoder" for one built in code):
///   - a mode no encoder knows: "unknown observation mode 'depth' (valid: state, rgb, pointcloud)";
///   - a kind that does not support the mode: "encoder.kind 'image' does not support observation mode
///     'state' (encoders for this data: auto, state)";
///   - a supported mode whose data lacks the encoder's input: "encoder.kind 'state' needs privileged
///     state (state_dim > 0), which this 'rgb' data does not carry (encoders for this data: auto,
///     image)"; with kind auto the message names the default it stands for ("encoder.kind 'auto'
///     (image) needs at least one camera, ...");
///   - cameras the data lacks: "encoder.cameras names 'wrist', which the data does not have (cameras:
///     front)";
///   - the encoder's own checks (e.g. PointNet colour without coloured points, a conv stack larger than
///     the image).
/// A config built in code is checked first (CheckValid: std::invalid_argument naming the field).

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "perception/encoder.h"

namespace difftop {

struct EncoderEntry {
  EncoderKind kind = EncoderKind::kAuto;
  /// The observation modes whose data the encoder can encode (it may need more, see missing_input).
  std::vector<std::string> modes;
  /// The mode for which kind: auto picks this encoder ("" for none).
  std::string auto_for;
  /// Empty if the data of `dims` carries what the encoder reads, else what it lacks.
  std::function<std::string(const ObsDims& dims)> missing_input;
  std::function<std::unique_ptr<Encoder<float>>(const EncoderConfig&, const ObsDims&, int n_obs, Rng*)>
      make_float;
  std::function<std::unique_ptr<Encoder<double>>(const EncoderConfig&, const ObsDims&, int n_obs, Rng*)>
      make_double;
  bool Supports(const std::string& mode) const;
};

/// Every encoder kind, in a fixed order.
const std::vector<EncoderEntry>& EncoderRegistry();
/// nullptr for kAuto or an unregistered kind.
const EncoderEntry* FindEncoder(EncoderKind kind);
/// "state", "rgb", "pointcloud": the observation modes (the union of the entries' modes, in that order).
const std::vector<std::string>& EncoderObservationModes();

/// The entry config.kind resolves to for `obs_mode` and data of `dims` (kind: auto -> the mode's
/// default); throws the ConfigErrors listed in the file comment.
const EncoderEntry& ResolveEncoder(const EncoderConfig& config, const std::string& obs_mode,
                                   const ObsDims& dims);

/// The encoder for `obs_mode` ("state", "rgb", "pointcloud") per config.kind (see ResolveEncoder), for
/// windows of `n_obs` frames of `dims`, initialized from `rng`. Cameras: config.cameras must be a subset
/// of dims.cameras (ConfigError listing them otherwise); the encoder uses dims.cameras as given (the
/// dataset loads exactly config.cameras). Throws std::invalid_argument for an invalid config built in
/// code or n_obs < 1.
template <class T>
std::unique_ptr<Encoder<T>> MakeEncoder(const EncoderConfig& config, const std::string& obs_mode,
                                        const ObsDims& dims, int n_obs, Rng* rng);

}  // namespace difftop
