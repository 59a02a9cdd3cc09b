# stack_cube: pick a 4 cm cube and place it on a 5 cm cube; success when it rests there, released.
name: stack_cube
description: Pick the red cube and stack it on the green cube, then let go.
horizon_steps: 60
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
  - name: cube
    shape: box
    size_m: [0.04, 0.04, 0.04]
    mass_kg: 0.1
    friction: 1.0
    rgba: [0.85, 0.15, 0.12, 1.0]
  - name: base
    shape: box
    size_m: [0.05, 0.05, 0.05]
    mass_kg: 0.3
    friction: 1.0
    rgba: [0.2, 0.65, 0.25, 1.0]

randomization:
  cube_xy_m: {low: [-0.12, -0.12], high: [0.12, 0.12]}
  cube_yaw_rad: {low: [-3.14159], high: [3.14159]}
  base_xy_m: {low: [-0.12, -0.12], high: [0.12, 0.12]}
  base_yaw_rad: {low: [-3.14159], high: [3.14159]}

success:
  height_tolerance_m: 0.005
  xy_tolerance_m: 0.02
  rest_speed_mps: 0.05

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
