#pragma once
/// BC-RNN (robomimic, Mandlekar et al. 2021): the shared encoder (perception/encoders.h) applied to every
/// frame, a stack of GRUs over a sequence of seq_len observations, and an MLP head that predicts, from the
/// GRU output of every step, the action of that step (directly, MSE, or as a Gaussian mixture,
/// baselines/gmm.h). Trained with truncated backpropagation through time over windows of seq_len steps.
///
///   BcRnnConfig config = LoadYamlFile<BcRnnConfig>("baselines/configs/bc_rnn.yaml", "bc_rnn");
///   DemoDataset data("demos.h5", BcRnnPolicy::DatasetOptions(config, "state"));
///   BcRnnPolicy policy(config, MakePolicyMetadata("bc_rnn", "", "state", data, task_name, task_yaml));
///   policy.Train(data, run_options);
///   policy.Reset(seed);  Eigen::VectorXf a = policy.Act(obs);   // one GRU step per call
///
/// Training windows. A window of sample (e, t) is steps i = 0 .. L - 1 (L = seq_len) with observation
/// o_{min(t + i, T - 1)} and action a_{min(t + i, T - 1)}: the action at window step i is the one taken
/// after the observation at step i (demo_file.h: obs[t] precedes actions[t]), and past the episode's
/// end both repeat the last step (robomimic's pad_seq_length). They come from DemoDataset with n_obs = 1
/// and horizon = L, asking for next observations (needs_next_obs): step 0 is the sample's window (o_t),
/// step i >= 1 its next-observation window i - 1 (o_{t+i}, clamped to T - 1), the actions its chunk
/// (a_t .. a_{t+L-1}, the last one repeated). (A dataset with n_obs = horizon = L would NOT be aligned:
/// its observation window ends at o_t while its chunk starts at a_t.) FillSequenceFrames builds them.
/// Every window starts from a zero hidden state; the loss is the mean over the B L steps (MSE: and the
/// na components) including the padded ones, as in BC and robomimic.
///
/// Acting (robomimic's BC_RNN.get_action): the policy keeps the GRU hidden states across steps and
/// resets them to zero every seq_len steps (at steps 0, L, 2L, ... after Reset), so step j of an episode
/// sees observations L floor(j / L) .. j, exactly a training window's prefix. It is a ChunkedPolicy with
/// n_obs = 1, horizon = 1 and n_action_steps = 1: each PredictChunk is one GRU step on the newest
/// observation, and advances the recurrent state. Hence, as a frozen base (learning/base_policy.h),
/// PredictChunkFrom must be called once per environment step, in order, after Reset (a dependent
/// with the base's horizon 1 predicts at every step and does exactly that).
/// GMM head: the action is per gmm.test_action (the most likely component's mean by default; sampling
/// draws from an Rng seeded by Reset, so an episode is a pure function of the seed).
///
/// Networks and flat parameters (TrainableModel): [encoder; rnn; head], tensors "encoder.<i>.<name>",
/// "rnn.<i>.<name>" (torch's GRU names: "rnn.0.weight_ih", ...), "head.<i>.<name>".
/// Checkpoint (learning/learned_policy.h): metadata, /networks/{encoder, rnn, head},
/// /normalizers/{proprio, state, action}; the loaded policy acts bit-identically to the saved one.
///
/// Not thread-safe (one policy per thread: it keeps workspaces and the recurrent state).

#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "baselines/gmm.h"
#include "core/dataset.h"
#include "core/nn/sequential.h"
#include "learning/learned_policy.h"
#include "perception/encoders.h"

namespace difftop {

struct RnnConfig {
  /// Width of each GRU's hidden state (robomimic: 400) and number of stacked GRUs (robomimic: 2).
  int hidden_dim = 400;
  int num_layers = 2;
  template <class A>
  void Serialize(A* a) {
    a->Visit("hidden_dim", &hidden_dim, Constraint::Range(1, 4096));
    a->Visit("num_layers", &num_layers, Constraint::Range(1, 8));
  }
};

struct BcRnnConfig {
  EncoderConfig encoder;
  RnnConfig rnn;
  /// MLP from the last GRU's output to the action (or the GMM's parameters); robomimic's default has no
  /// hidden layer (hidden_dims: []).
  nn::MlpConfig head;
  GmmConfig gmm;
  /// Steps per training window and between hidden-state resets when acting (robomimic: 10).
  int seq_len = 10;
  nn::Normalizer::Kind obs_normalizer = nn::Normalizer::Kind::kMeanStd;
  TrainConfig train;

  template <class A>
  void Serialize(A* a) {
    a->Visit("encoder", &encoder);
    a->Visit("rnn", &rnn);
    a->Visit("head", &head);
    a->Visit("gmm", &gmm);
    a->Visit("seq_len", &seq_len, Constraint::Range(1, 256));
    a->Visit("obs_normalizer", &obs_normalizer);
    a->Visit("train", &train);
  }
};

/// The training windows of a batch filled with next observations from a dataset with n_obs = 1 and
/// horizon = seq_len (see the file comment): *frames gets B seq_len windows of one frame, window
/// b seq_len + i = step i of sample b (nn::Gru's column order). Throws std::invalid_argument when the
/// batch does not have that shape.
void FillSequenceFrames(const DemoBatch& batch, const ObsDims& dims, int seq_len, ObsBatch* frames);

class BcRnnPolicy final : public LearnedPolicy {
 public:
  using Config = BcRnnConfig;
  static constexpr char kKind[] = "bc_rnn";
  /// The dataset BC-RNN trains with: the mode, config's cameras, n_obs = 1, horizon = seq_len, and the
  /// split of config.train.
  static DemoDatasetOptions DatasetOptions(const BcRnnConfig& config, const std::string& obs_mode,
                                           const ChunkedPolicy* base = nullptr);

  /// Networks initialized from Rng(config.train.seed); metadata gives the observation mode, dims and
  /// action_dim (its policy_kind and policy_config_yaml are set here). BC-RNN takes no base.
  BcRnnPolicy(const BcRnnConfig& config, PolicyMetadata metadata, BasePolicy base = {});

  // TrainableModel
  bool needs_next_obs() const override { return true; }
  double Loss(const DemoBatch& batch, const nn::ForwardContext& ctx, nn::Vector<float>* grad) override;

  /// The head's output for B sequences of seq_len raw frames (frame b seq_len + i = step i of sequence
  /// b, as FillSequenceFrames writes them), evaluation mode, each sequence from a zero hidden state:
  /// na x (B seq_len) actions without GMM, GmmParamRows(modes, na) x (B seq_len) parameters with it.
  const Eigen::MatrixXf& PredictSequences(const ObsBatch& frames);
  /// Steps taken since Reset (the recurrent state was reset at every multiple of seq_len).
  int steps_since_reset() const { return step_; }

  const BcRnnConfig& config() const { return config_; }
  const Encoder<float>& encoder() const { return *encoder_; }
  const nn::Sequential<float>& rnn() const { return rnn_; }
  const nn::Sequential<float>& head() const { return head_; }

 protected:
  /// One GRU step on history.back() (see the file comment).
  Eigen::MatrixXf PredictChunk(const std::deque<Observation>& history) override;
  void OnEpisodeStart(uint64_t seed) override;

 private:
  const Eigen::MatrixXf& Forward(const ObsBatch& frames, const nn::ForwardContext& ctx);

  BcRnnConfig config_;
  std::unique_ptr<Encoder<float>> encoder_;
  nn::Sequential<float> rnn_, head_;
  // Acting: steps since Reset, the hidden state of every GRU, the sampling Rng.
  int step_ = 0;
  std::vector<Eigen::VectorXf> hidden_;
  Rng rng_;
  // Workspaces (per call; reused).
  Encoder<float>::Workspace enc_ws_;
  nn::Sequential<float>::Workspace rnn_ws_, head_ws_;
  ObsBatch seq_frames_, frames_, step_frame_;
  Eigen::MatrixXf z_, dy_, dh_, dz_, targets_;
  Eigen::VectorXf gi_, gh_, x_;
  nn::Vector<float> grad_encoder_, grad_rnn_, grad_head_;
};

}  // namespace difftop
