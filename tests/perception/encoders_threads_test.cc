// The CNN and PointNet encoders give bit-identical latents, parameter gradients and input gradients for 1
// and 2 compute threads (core/parallel.h), batch 64, the image encoder in training mode (random shift).

#include <gtest/gtest.h>

#include "core/parallel.h"
#include "tests/perception/encoder_testing.h"

namespace difftop {
namespace {

using testing::Dims;
using testing::RandomBatch;
using testing::SmallConfig;

struct EncoderOutputs {
  Eigen::MatrixXf z;
  Eigen::VectorXf grad;
  ObsBatch d_obs;
};

EncoderOutputs EncodeAndBackward(const std::string& mode, const ObsDims& dims, int threads) {
  SetComputeThreads(threads);
  const int batch = 64, n_obs = 2;
  EncoderConfig config = SmallConfig();
  config.image.image_size = 24;  // conv outputs 11 x 11 and 9 x 9; 8 tasks of samples
  config.pointnet.point_dims = {16, 32};
  Rng rng(5);
  const auto enc = MakeEncoder<float>(config, mode, dims, n_obs, &rng);
  const ObsBatchT<double> obs_d = RandomBatch(dims, batch, n_obs, &rng);
  ObsBatch obs;
  obs.Resize(dims, batch, n_obs);
  obs.proprio = obs_d.proprio.cast<float>();
  obs.points = obs_d.points.cast<float>();
  obs.rgb = obs_d.rgb;
  Encoder<float>::Workspace ws;
  EncoderOutputs out;
  Rng aug(9);
  enc->Encode(obs, {/*training=*/true, &aug}, &out.z, &ws);
  Eigen::MatrixXf dz(out.z.rows(), out.z.cols());
  for (Eigen::Index i = 0; i < dz.size(); ++i) dz(i) = static_cast<float>(rng.Uniform(-1, 1));
  out.grad = Eigen::VectorXf::Zero(enc->num_parameters());
  out.d_obs.Resize(dims, batch, n_obs);
  enc->Backward(dz, &ws, &out.grad, &out.d_obs);
  SetComputeThreads(1);
  return out;
}

class EncoderThreads : public ::testing::Test {
 protected:
  void TearDown() override { SetComputeThreads(1); }
};

TEST_F(EncoderThreads, ImageEncoderIsBitIdenticalForOneAndTwoThreads) {
  const ObsDims dims = Dims(3, 0, {{"front", 24, 24}}, 0, 0);
  const EncoderOutputs one = EncodeAndBackward("rgb", dims, 1), two = EncodeAndBackward("rgb", dims, 2);
  EXPECT_GT(one.grad.cwiseAbs().maxCoeff(), 0.0f);
  EXPECT_TRUE(one.z == two.z);
  EXPECT_TRUE(one.grad == two.grad);
  EXPECT_TRUE(one.d_obs.proprio == two.d_obs.proprio);
}

TEST_F(EncoderThreads, PointNetEncoderIsBitIdenticalForOneAndTwoThreads) {
  const ObsDims dims = Dims(3, 0, {}, 3, 64);
  const EncoderOutputs one = EncodeAndBackward("pointcloud", dims, 1);
  const EncoderOutputs two = EncodeAndBackward("pointcloud", dims, 2);
  EXPECT_GT(one.grad.cwiseAbs().maxCoeff(), 0.0f);
  EXPECT_GT(one.d_obs.points.cwiseAbs().maxCoeff(), 0.0f);
  EXPECT_TRUE(one.z == two.z);
  EXPECT_TRUE(one.grad == two.grad);
  EXPECT_TRUE(one.d_obs.points == two.d_obs.points);
}

}  // namespace
}  // namespace difftop
