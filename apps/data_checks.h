#pragma once
/// Checks that data files fit the task they are used with, made before the work starts, each a DataError
/// naming the file, the object in it and what it should hold:
///  - demonstrations given to `difftop train`: one action column per action of the task's robot
///    ("demos.h5: /data/demo_0/actions: 7 columns, but task 'lift_cube' has 5 actions (x, y, z, yaw,
///    gripper): the file belongs to another task or was edited");
///  - a checkpoint evaluated on the task stored in it: the observation sizes and action_dim its networks
///    were built for (/metadata/obs_dims_yaml, /metadata/action_dim) must be those the task produces (an
///    edited or swapped /metadata/task_config_yaml otherwise fails mid-episode with an internal error).

#include <string>

#include "envs/task_config.h"
#include "learning/policy_checkpoint.h"

namespace difftop {

/// DataError unless the actions of `demos_path` have task.robot.action_dim() columns. Reads only the
/// file's summary (core/demo_file.h ReadDemoFileInfo).
void CheckDemosFitTask(const std::string& demos_path, const TaskConfig& task);

/// DataError naming `checkpoint_path` unless a freshly reset environment of `task`, in the checkpoint's
/// observation mode, produces observations and actions of the sizes in `metadata`.
void CheckCheckpointFitsTask(const std::string& checkpoint_path, const PolicyMetadata& metadata,
                             const TaskConfig& task);

}  // namespace difftop
