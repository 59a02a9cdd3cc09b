#include "tests/baselines/episode_testing.h"

#include "core/demo_file.h"

namespace difftop::testing {

std::vector<Observation> EpisodeObservations(const std::string& path, int e) {
  const DemoEpisode ep = ReadDemoEpisode(path, e);
  std::vector<Observation> out;
  for (int64_t t = 0; t < ep.num_samples(); ++t) {
    Observation o;
    o.proprio = Eigen::Map<const Eigen::VectorXf>(ep.obs.at("agent_pos").f32.data() + t * 6, 6);
    o.state = Eigen::Map<const Eigen::VectorXf>(ep.obs.at("object").f32.data() + t * 4, 4);
    if (ep.obs.count("rgb_front")) {
      const ObsArray& a = ep.obs.at("rgb_front");
      CameraImage img;
      img.name = "front";
      img.intrinsics.height = static_cast<int>(a.step_shape[0]);
      img.intrinsics.width = static_cast<int>(a.step_shape[1]);
      img.rgb.assign(a.u8.begin() + t * a.step_size(), a.u8.begin() + (t + 1) * a.step_size());
      o.images.push_back(img);
    }
    if (ep.obs.count("points")) {
      const ObsArray& a = ep.obs.at("points");
      o.points = Eigen::Map<const Eigen::MatrixXf>(a.f32.data() + t * a.step_size(), 3, a.step_shape[0]);
    }
    out.push_back(o);
  }
  return out;
}

}  // namespace difftop::testing
