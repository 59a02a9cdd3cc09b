# reach: move the gripper to a random target point (a visual-only sphere); dense reward 1 - tanh(5 d).
name: reach
description: Move the gripper's fingertip centre to a random target point in the workspace.
horizon_steps: 40
control_hz: 10
physics_hz: 240
solver_iterations: 50

robot:
  kind: gripper
  actions: [x, y, z]
  max_delta_pos_m: 0.02
  home_position_m: [0.0, 0.0, 0.2]

objects:
  - name: table
    shape: box
    size_m: [1.0, 1.0, 0.05]
    position_m: [0.0, 0.0, -0.025]
    rgba: [0.78, 0.74, 0.68, 1.0]
    friction: 1.0
  - name: target
    shape: sphere
    radius_m: 0.015
    collision: false
    rgba: [0.15, 0.75, 0.2, 1.0]

randomization:
  target_xyz_m: {low: [-0.15, -0.15, 0.05], high: [0.15, 0.15, 0.3]}

success:
  distance_m: 0.02
  reward_scale_per_m: 5.0

cameras:
  - name: front
    width: 84
    height: 84
    fov_deg: 55
    position_m: [0.5, 0.0, 0.45]
    look_at_m: [0.0, 0.0, 0.12]

observations: [state, rgb, pointcloud]

pointcloud:
  frame: world
  crop: true
  crop_min_m: [-0.3, -0.3, 0.005]
  crop_max_m: [0.3, 0.3, 0.45]
  voxel_size_m: 0.005
  num_points: 512

demos: {episodes: 100, seed_start: 0}
validation: {episodes: 50, seed_start: 50000}
eval: {episodes: 50, seed_start: 100000}  # the test seeds (docs/protocol.md)
