# peg_insertion: insert a square peg (2.2-3 cm wide, 8-10 cm long) into a square hole with 4 mm of
# total clearance, through a 10 x 10 x 4 cm block; peg size and both poses are randomized.
name: peg_insertion
description: Grasp the peg and insert it at least 2.5 cm into the hole of the block.
horizon_steps: 80
control_hz: 10
physics_hz: 240
solver_iterations: 50

robot:
  kind: gripper
  actions: [x, y, z, yaw, gripper]
  max_delta_pos_m: 0.02
  max_delta_yaw_rad: 0.2
  home_position_m: [0.0, 0.0, 0.2]

objects:
  - name: table
    shape: box
    size_m: [1.0, 1.0, 0.05]
    position_m: [0.0, 0.0, -0.025]
    rgba: [0.78, 0.74, 0.68, 1.0]
    friction: 1.0
  - name: peg
    shape: box
    size_m: [0.026, 0.026, 0.09]  # replaced per episode by peg_width_m x peg_width_m x peg_height_m
    mass_kg: 0.05
    friction: 1.0
    rgba: [0.9, 0.6, 0.1, 1.0]
  - name: hole
    shape: box
    size_m: [0.1, 0.1, 0.04]  # the block's outer extents; the class cuts the square hole through it
    friction: 0.5
    rgba: [0.25, 0.4, 0.75, 1.0]

randomization:
  peg_width_m: {low: [0.022], high: [0.03]}
  peg_height_m: {low: [0.08], high: [0.1]}
  peg_xy_m: {low: [-0.15, -0.15], high: [0.15, 0.15]}
  peg_yaw_rad: {low: [-3.14159], high: [3.14159]}
  hole_xy_m: {low: [-0.1, -0.1], high: [0.1, 0.1]}
  hole_yaw_rad: {low: [-3.14159], high: [3.14159]}

success:
  insertion_depth_m: 0.025
  clearance_m: 0.004
  max_tilt_rad: 0.2

cameras:
  - name: front
    width: 84
    height: 84
    fov_deg: 55
    position_m: [0.36, 0.0, 0.34]
    look_at_m: [0.0, 0.0, 0.06]

observations: [state, rgb, pointcloud]

pointcloud:
  frame: world
  crop: true
  crop_min_m: [-0.3, -0.3, 0.005]
  crop_max_m: [0.3, 0.3, 0.4]
  voxel_size_m: 0.005
  num_points: 512

demos: {episodes: 100, seed_start: 0}
validation: {episodes: 50, seed_start: 50000}
eval: {episodes: 50, seed_start: 100000}  # the test seeds (docs/protocol.md)
