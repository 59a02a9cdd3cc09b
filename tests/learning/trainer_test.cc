// The generic training loop (learning/trainer.h) with a fake one-parameter model: batches come from
// shuffled epochs of the train split only, the model ends with the inference (EMA) weights, periodic
// checkpoints carry the training state, and a non-finite loss stops with the step named.
#include "learning/trainer.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <map>
#include <set>

#include "core/json_io.h"
#include "learning/parameter_groups.h"
#include "learning/policy_checkpoint.h"
#include "core/paths.h"
#include "tests/baselines/baselines_testing.h"

namespace difftop {
namespace {

using testing::ErrorOf;
using ::testing::HasSubstr;
using testing::ToyDemoOptions;
using testing::WriteToyDemos;

// Loss = mean over the batch of (theta - target)^2 with target = t / 10 of each sample.
class FakeModel : public TrainableModel {
 public:
  std::vector<nn::ParameterTensor> parameter_tensors() const override { return {{"theta", {1}, 0}}; }
  nn::Vector<float> GetParameters() const override { return theta_; }
  void SetParameters(const nn::Vector<float>& theta) override { theta_ = theta; }
  bool needs_next_obs() const override { return want_next_; }
  double Loss(const DemoBatch& batch, const nn::ForwardContext& ctx, nn::Vector<float>* grad) override {
    if (ctx.training) {
      ++calls_;
      for (const SampleIndex& s : batch.samples) seen_.push_back(s);
      EXPECT_NE(ctx.rng, nullptr);
    }
    EXPECT_EQ(batch.next_obs.batch_size, want_next_ ? batch.size() * horizon_ : 0);
    if (ctx.training && calls_ == nan_at_) return std::numeric_limits<double>::quiet_NaN();
    double loss = 0.0, g = 0.0;
    for (const SampleIndex& s : batch.samples) {
      const double d = theta_[0] - s.t / 10.0;
      loss += d * d;
      g += 2 * d;
    }
    if (grad != nullptr) (*grad)[0] += static_cast<float>(g / batch.size());
    return loss / batch.size();
  }
  void WriteCheckpoint(CheckpointWriter* w) const override {
    w->SetMetadata("policy_kind", "fake");
    w->WriteParameters("theta", parameter_tensors(), theta_);
  }

  nn::Vector<float> theta_ = nn::Vector<float>::Zero(1);
  std::vector<SampleIndex> seen_;
  int calls_ = 0;
  int nan_at_ = -1;
  bool want_next_ = false;
  int horizon_ = 0;
};

class TrainerTest : public testing::ScratchDirTest {
 protected:
  DemoDataset Data(double val_fraction) {
    const std::string path = Path("toy.h5");
    WriteToyDemos(path, ToyDemoOptions{.episodes = 6, .steps = 5, .rgb = false, .points = false});
    DemoDatasetOptions o;
    o.val_fraction = val_fraction;
    o.horizon = 3;
    return DemoDataset(path, o);
  }
  static TrainConfig Config(int64_t steps, int batch) {
    TrainConfig c;
    c.steps = steps;
    c.batch_size = batch;
    c.log_every = 1;
    c.val_every = 0;
    c.optimizer.lr = 0.05;
    return c;
  }
};

TEST_F(TrainerTest, BatchesAreShuffledEpochsOfTheTrainSplitOnly) {
  const DemoDataset data = Data(0.34);
  ASSERT_EQ(data.val_episodes().size(), 2u);
  const int n = static_cast<int>(data.train_samples().size());  // 4 episodes x 5 steps
  ASSERT_EQ(n, 20);
  FakeModel model;
  TrainOptions run;
  run.progress = false;
  RunTraining(Config(10, 4), data, &model, run);  // 40 samples: exactly two epochs
  ASSERT_EQ(model.seen_.size(), 40u);
  for (int epoch = 0; epoch < 2; ++epoch) {
    std::multiset<std::pair<int, int>> got;
    for (int i = 0; i < n; ++i)
      got.insert({model.seen_[epoch * n + i].episode, model.seen_[epoch * n + i].t});
    std::multiset<std::pair<int, int>> expected;
    for (const SampleIndex& s : data.train_samples()) expected.insert({s.episode, s.t});
    EXPECT_EQ(got, expected) << "epoch " << epoch << " visits every train sample once";
  }
  EXPECT_NE(std::vector<SampleIndex>(model.seen_.begin(), model.seen_.begin() + n),
            std::vector<SampleIndex>(model.seen_.begin() + n, model.seen_.end()))
      << "each epoch has its own permutation";
  EXPECT_NE(model.seen_.front(), data.train_samples().front()) << "shuffled, not in order";
}

TEST_F(TrainerTest, TheModelEndsWithTheInferenceWeights) {
  const DemoDataset data = Data(0.0);
  TrainOptions run;
  run.progress = false;
  FakeModel plain, averaged;
  TrainConfig c = Config(200, 8);
  const TrainSummary s = RunTraining(c, data, &plain, run);
  // The optimum is the mean target, 0.2 (t = 0..4 over 10).
  EXPECT_NEAR(plain.theta_[0], 0.2, 0.02);
  EXPECT_LT(s.final_train_loss, s.first_loss);
  c.use_ema = true;
  c.ema.warmup = false;
  c.ema.max_decay = 0.99;
  RunTraining(c, data, &averaged, run);
  // The EMA lags the raw weights that start at 0 and rise: it ends below them (0.99^200 of the start).
  EXPECT_LT(averaged.theta_[0], plain.theta_[0] - 0.01);
  EXPECT_GT(averaged.theta_[0], 0.1);
}

// The in-training evaluation (TrainOptions::evaluate): called at every k-th step and at the last, with the
// model holding the inference weights (the EMA's); whatever the callback does to the parameters, training
// goes on from its own weights and ends where it ends without it; each call is a log line.
TEST_F(TrainerTest, InTrainingEvaluationSeesTheInferenceWeightsAndChangesNothing) {
  const DemoDataset data = Data(0.0);
  TrainConfig c = Config(10, 4);
  c.use_ema = true;
  c.ema.warmup = false;
  c.ema.max_decay = 0.9;
  TrainOptions plain_run;
  plain_run.progress = false;
  FakeModel plain, evaluated;
  RunTraining(c, data, &plain, plain_run);
  TrainOptions run;
  run.progress = false;
  run.out_dir = Path("run");
  run.evaluate_every = 4;
  std::vector<int64_t> steps;
  std::vector<float> seen;
  run.evaluate = [&](int64_t step) {
    steps.push_back(step);
    seen.push_back(evaluated.theta_[0]);
    evaluated.theta_[0] = 123.0f;  // a careless callback: the loop restores the training weights
    InTrainingEval e;
    e.episodes = 2;
    e.success_once = 0.5;
    e.metrics["m"] = static_cast<double>(step);
    return e;
  };
  const TrainSummary s = RunTraining(c, data, &evaluated, run);
  EXPECT_EQ(steps, (std::vector<int64_t>{4, 8, 10}));
  EXPECT_EQ(evaluated.theta_[0], plain.theta_[0]) << "bit-identical with and without the evaluation";
  ASSERT_EQ(seen.size(), 3u);
  EXPECT_EQ(seen.back(), plain.theta_[0]) << "the last evaluation sees the final (EMA) weights";
  ASSERT_EQ(s.evaluations.size(), 3u);
  EXPECT_EQ(s.evaluations[1].first, 8);
  int lines = 0;
  for (const Json& line : ReadJsonLines(Path("run/train_log.jsonl"))) {
    if (!line.contains("validation_eval")) continue;
    ++lines;
    EXPECT_EQ(line.at("validation_eval").at("success_once").get<double>(), 0.5);
    EXPECT_EQ(line.at("validation_eval").at("metrics").at("m").get<double>(), line.at("step").get<double>());
    EXPECT_GE(line.at("wall_s").get<double>(), line.at("train_s").get<double>());
  }
  EXPECT_EQ(lines, 3);
  TrainOptions missing;
  missing.progress = false;
  missing.evaluate_every = 2;
  FakeModel m;
  EXPECT_THROW(RunTraining(c, data, &m, missing), std::invalid_argument);
}

TEST_F(TrainerTest, TrainingStepsAreTheLoopsSteps) {
  // The steps a benchmark times (TrainingSteps) see the same batches and reach the same weights as
  // RunTraining, EMA included.
  const DemoDataset data = Data(0.34);
  TrainOptions run;
  run.progress = false;
  TrainConfig c = Config(7, 4);
  c.use_ema = true;
  c.ema.warmup = false;
  c.ema.max_decay = 0.9;
  FakeModel looped, stepped;
  RunTraining(c, data, &looped, run);
  TrainingSteps steps(c, data, &stepped);
  double first_loss = 0.0;
  for (int64_t i = 1; i <= c.steps; ++i) {
    const TrainingSteps::Result r = steps.Step(i, "steps");
    if (i == 1) first_loss = r.loss;
    EXPECT_GT(r.lr, 0.0);
  }
  EXPECT_EQ(stepped.seen_, looped.seen_);
  EXPECT_GT(first_loss, 0.0);
  EXPECT_EQ(stepped.theta_[0], steps.theta()[0]) << "the model holds the training weights between steps";
  ASSERT_NE(steps.ema(), nullptr);
  EXPECT_EQ(steps.inference_weights()[0], looped.theta_[0]) << "RunTraining ends with the EMA's weights";
  EXPECT_NE(steps.inference_weights()[0], steps.theta()[0]);
  stepped.nan_at_ = stepped.calls_ + 1;
  EXPECT_THAT(ErrorOf<std::runtime_error>([&] { steps.Step(8, "my label"); }),
              HasSubstr("my label: the loss or its gradient is not finite at step 8"));
}

TEST_F(TrainerTest, NonFiniteLossStopsWithTheStepAndKeepsEarlierCheckpoints) {
  const DemoDataset data = Data(0.0);
  FakeModel model;
  model.nan_at_ = 7;
  TrainConfig c = Config(20, 4);
  c.checkpoint_every = 5;
  TrainOptions run;
  run.progress = false;
  run.label = "train fake";
  run.out_dir = Path("run");
  EXPECT_THAT(ErrorOf<std::runtime_error>([&] { RunTraining(c, data, &model, run); }),
              HasSubstr("train fake: the loss or its gradient is not finite at step 7"));
  const CheckpointReader r(CheckpointPath(run.out_dir));
  EXPECT_EQ(r.GetMetadata("train_step"), "5");
  EXPECT_EQ(r.GetMetadata("policy_kind"), "fake");
  nn::Adam<float> adam(1, c.optimizer);
  r.ReadAdam("train", model.parameter_tensors(), &adam);
  EXPECT_EQ(adam.step(), 5);
  EXPECT_EQ(ReadJsonLines(run.out_dir + "/train_log.jsonl").size(), 6u);
}

TEST_F(TrainerTest, LogsTheScheduledLearningRateAndValidation) {
  const DemoDataset data = Data(0.34);
  FakeModel model;
  model.want_next_ = true;
  model.horizon_ = 3;
  TrainConfig c = Config(10, 4);
  c.log_every = 5;
  c.val_every = 5;
  c.optimizer.schedule = {nn::LrScheduleKind::kCosine, 0, 10, 0.0};
  TrainOptions run;
  run.progress = false;
  run.out_dir = Path("run");
  run.resolved_config_yaml = "answer: 42\n";
  const TrainSummary s = RunTraining(c, data, &model, run);
  const std::vector<Json> log = ReadJsonLines(run.out_dir + "/train_log.jsonl");
  ASSERT_EQ(log.size(), 2u);
  EXPECT_NEAR(log[0].at("lr").get<double>(), 0.05 * 0.5 * (1 + std::cos(M_PI * 4 / 10)), 1e-9);
  EXPECT_GT(log[0].at("lr").get<double>(), log[1].at("lr").get<double>());
  EXPECT_TRUE(log[0].contains("val_loss"));
  EXPECT_DOUBLE_EQ(log[1].at("val_loss").get<double>(), s.final_val_loss);
  EXPECT_DOUBLE_EQ(s.final_val_loss, EvaluateLoss(data, data.val_samples(), 4, &model));
  EXPECT_EQ(ReadFile(run.out_dir + "/config.yaml"), "answer: 42\n");
}

}  // namespace
}  // namespace difftop

namespace difftop {
namespace {

// A part with a flat parameter vector, as an encoder or a network has.
struct ToyPart {
  Eigen::VectorXf theta;
  std::string name;
  nn::Index num_parameters() const { return theta.size(); }
  const Eigen::VectorXf& parameters() const { return theta; }
  void set_parameters(const Eigen::VectorXf& t) { theta = t; }
  std::vector<nn::ParameterTensor> parameter_tensors() const {
    if (theta.size() == 0) return {};
    nn::ParameterTensor t;
    t.name = name;
    t.offset = 0;
    t.shape = {theta.size()};
    return {t};
  }
};

TEST(ParameterGroups, ConcatenateAndSplitThePartsAndRejectAWrongSize) {
  ToyPart a{Eigen::VectorXf::LinSpaced(3, 1.0f, 3.0f), "w"}, empty{Eigen::VectorXf(0), "x"},
      b{Eigen::VectorXf::Constant(2, 9.0f), "b"};
  ParameterGroups groups;
  groups.Add("encoder", &a);
  groups.Add("posterior", &empty);
  groups.Add("head", &b);
  EXPECT_THROW(groups.Add("head", &b), std::invalid_argument);
  const Eigen::VectorXf theta = groups.Get();
  ASSERT_EQ(theta.size(), 5);
  EXPECT_EQ(theta.head(3), a.theta);
  EXPECT_EQ(theta.tail(2), b.theta);
  EXPECT_EQ(groups.offset("head"), 3);
  EXPECT_EQ(groups.size("posterior"), 0);
  EXPECT_THROW(groups.offset("decoder"), std::out_of_range);
  const std::vector<nn::ParameterTensor> tensors = groups.tensors();
  ASSERT_EQ(tensors.size(), 2u);
  EXPECT_EQ(tensors[1].name, "head.b");
  EXPECT_EQ(tensors[1].offset, 3);
  groups.Set(Eigen::VectorXf::LinSpaced(5, 10.0f, 14.0f), "Toy::SetParameters");
  EXPECT_EQ(a.theta, Eigen::VectorXf::LinSpaced(3, 10.0f, 12.0f));
  EXPECT_EQ(b.theta, Eigen::VectorXf::LinSpaced(2, 13.0f, 14.0f));
  EXPECT_THAT([&] { groups.Set(Eigen::VectorXf(6), "Toy::SetParameters"); },
              ::testing::ThrowsMessage<std::invalid_argument>(
                  ::testing::StrEq("Toy::SetParameters: expected 5 values, got 6")));
}

}  // namespace
}  // namespace difftop
