#include <iostream>

#include "apps/commands.h"
#include "core/errors.h"
#include "core/paths.h"
#include "envs/env.h"
#include "perception/image_io.h"
#include "perception/point_cloud.h"
#include "tasks/registry.h"

namespace difftop {

Command RenderCommand() {
  Command c;
  c.spec.name = "render";
  c.spec.summary = "render every camera of a task's initial state, and its point cloud";
  c.spec.description =
      "Resets the task with the given seed and writes, for every camera <cam>: <cam>_rgb.png,\n"
      "<cam>_depth.png (a visualized depth: near bright, far dark, no hit black) and <cam>_seg.png (one\n"
      "colour per object id), plus points.pcd, the processed point cloud (the task's pointcloud settings).";
  c.spec.options = {
      {"task", "<name|file.yaml>", "registered task name or path of a task YAML file", "", true},
      {"seed", "<s>", "episode seed", "0"},
      {"out", "<dir>", "output directory (created if missing)", "", true},
  };
  c.run = [](const ParsedArgs& args) {
    const int64_t seed = args.GetInt64("seed");
    if (seed < 0) throw ConfigError({"--seed"}, "must be >= 0 (an episode seed), got " + std::to_string(seed));
    const TaskConfig config = LoadTaskConfig(args.get("task"));
    EnvOptions options;
    options.keep_depth = true;
    Env env(MakeTask(config), options);
    env.Reset(static_cast<uint64_t>(seed));
    const std::string out = args.get("out");
    MakeDirs(out);
    const std::vector<CameraImage> views = env.RenderAll();
    for (const CameraImage& v : views) {
      WriteRgbPng(v, out + "/" + v.name + "_rgb.png");
      WriteDepthPng(v, out + "/" + v.name + "_depth.png");
      WriteSegmentationPng(v, out + "/" + v.name + "_seg.png");
      std::cout << "wrote " << out << "/" << v.name << "_{rgb,depth,seg}.png (" << v.intrinsics.width << "x"
                << v.intrinsics.height << ")\n";
    }
    const PointCloudResult pc = env.ComputePointCloud(views);
    if (pc.empty) {
      std::cerr << "warning: the point cloud is empty (nothing inside the crop box); points.pcd not written\n";
      return 1;
    }
    SavePcd(out + "/points.pcd", pc.points);
    std::cout << "wrote " << out << "/points.pcd (" << pc.points.cols() << " points in frame '"
              << config.pointcloud.frame << "'; " << pc.num_raw << " raw, " << pc.num_cropped << " after crop, "
              << pc.num_voxels << " after voxel grid)\n";
    const std::vector<std::string> names = env.segmentation_names();
    std::cout << "segmentation ids:";
    for (std::size_t i = 0; i < names.size(); ++i) std::cout << " " << i << "=" << names[i];
    std::cout << "\n";
    return 0;
  };
  return c;
}

}  // namespace difftop
