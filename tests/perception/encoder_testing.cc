#include "tests/perception/encoder_testing.h"

namespace difftop::testing {

using Mat = Eigen::MatrixXd;

EncoderConfig SmallConfig() {
  EncoderConfig c;
  c.latent_dim = 5;
  c.state.hidden_dims = {7, 6};
  c.image.image_size = 11;
  c.image.channels = 3;
  c.image.kernels = {3, 3};
  c.image.strides = {2, 1};
  c.image.random_shift_pad = 2;
  c.pointnet.point_dims = {4, 6};
  return c;
}

ObsDims Dims(int proprio_dim, int state_dim, std::vector<CameraDims> cameras, int point_rows,
             int num_points) {
  ObsDims d;
  d.proprio_dim = proprio_dim;
  d.state_dim = state_dim;
  d.cameras = std::move(cameras);
  d.point_rows = point_rows;
  d.num_points = num_points;
  return d;
}

ObsBatchT<double> RandomBatch(const ObsDims& dims, int batch_size, int n_obs, Rng* rng) {
  ObsBatchT<double> obs;
  obs.Resize(dims, batch_size, n_obs);
  for (Eigen::Index i = 0; i < obs.proprio.size(); ++i) obs.proprio.data()[i] = rng->Uniform(-1, 1);
  for (Eigen::Index i = 0; i < obs.state.size(); ++i) obs.state.data()[i] = rng->Uniform(-1, 1);
  for (Eigen::Index i = 0; i < obs.points.size(); ++i) obs.points.data()[i] = rng->Uniform(-0.3, 0.3);
  for (auto& img : obs.rgb) {
    for (auto& px : img) px = static_cast<uint8_t>(rng->UniformInt(256));
  }
  return obs;
}

void RandomizeParameters(Encoder<double>* enc, Rng* rng, double scale) {
  Eigen::VectorXd* p = enc->mutable_parameters();
  for (Eigen::Index i = 0; i < p->size(); ++i) (*p)(i) = rng->Uniform(-scale, scale);
}

EncoderFdErrors CheckEncoderGradients(Encoder<double>* enc, ObsBatchT<double> obs, bool training,
                                      uint64_t seed) {
  Rng rng(seed);
  const Mat R = Mat::NullaryExpr(enc->latent_dim(), obs.batch_size, [&] { return rng.Uniform(-1, 1); });
  const uint64_t aug_seed = seed + 1;
  auto objective = [&] {
    Encoder<double>::Workspace ws;
    Rng aug(aug_seed);
    Mat z;
    enc->Encode(obs, {training, &aug}, &z, &ws);
    return (R.array() * z.array()).sum();
  };
  Encoder<double>::Workspace ws;
  Rng aug(aug_seed);
  Mat z;
  enc->Encode(obs, {training, &aug}, &z, &ws);
  Eigen::VectorXd grad = Eigen::VectorXd::Zero(enc->num_parameters());
  ObsBatchT<double> d_obs;
  enc->Backward(R, &ws, &grad, &d_obs);
  EncoderFdErrors e;
  e.parameters = numdiff::Compare(grad, numdiff::Gradient(enc->mutable_parameters(), objective));
  e.proprio = numdiff::Compare(d_obs.proprio, numdiff::Gradient(&obs.proprio, objective));
  if (obs.state.size() > 0) e.state = numdiff::Compare(d_obs.state, numdiff::Gradient(&obs.state, objective));
  if (obs.points.size() > 0)
    e.points = numdiff::Compare(d_obs.points, numdiff::Gradient(&obs.points, objective));
  return e;
}

}  // namespace difftop::testing
