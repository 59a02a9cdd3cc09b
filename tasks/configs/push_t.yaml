# push_t: push a T-shaped block onto a fixed target footprint (Diffusion Policy's Push-T, in 3D).
# The T is assets/meshes/t_block.obj scaled by 2 (bar 0.2 x 0.05, stem 0.05 x 0.15, 0.03 high, origin at
# the centroid): coverage is relative, so the bigger T needs 4.4 mm rather than 2.2 mm of precision.
name: push_t
description: Push a T-shaped block with a round pusher until it covers the green target footprint (coverage >= 0.95).
horizon_steps: 300
end_on_success_steps: 1  # as Diffusion Policy's Push-T: the episode ends when coverage reaches the threshold
control_hz: 10
physics_hz: 240
solver_iterations: 20

robot:
  kind: pusher
  actions: [x, y]
  max_delta_pos_m: 0.025
  home_position_m: [0.0, -0.3, 0.004]  # the pusher's bottom face 4 mm above the table
  workspace_min_m: [-0.35, -0.35, 0.0]
  workspace_max_m: [0.35, 0.35, 0.2]
  pusher_radius_m: 0.012
  friction: 0.5

objects:
  - name: table
    shape: box
    size_m: [1.0, 1.0, 0.05]
    position_m: [0.0, 0.0, -0.025]
    rgba: [0.78, 0.74, 0.68, 1.0]
    friction: 1.0
  # The block: parts[0] is the bar, parts[1] the stem (t_block.obj's boxes, doubled).
  - name: block
    shape: compound
    parts:
      - {shape: box, size_m: [0.2, 0.05, 0.03], position_m: [0.0, 0.042857142857, 0.0]}
      - {shape: box, size_m: [0.05, 0.15, 0.03], position_m: [0.0, -0.057142857143, 0.0]}
    mass_kg: 0.3
    friction: 0.5
    linear_damping: 0.5
    angular_damping: 0.5
    rgba: [0.45, 0.52, 0.62, 1.0]
  # The target footprint: the block's parts, 1 mm thick, flush with the table; visual only.
  - name: goal
    shape: compound
    parts:
      - {shape: box, size_m: [0.2, 0.05, 0.001], position_m: [0.0, 0.042857142857, 0.0]}
      - {shape: box, size_m: [0.05, 0.15, 0.001], position_m: [0.0, -0.057142857143, 0.0]}
    position_m: [0.0, 0.0, 0.0005]
    collision: false
    rgba: [0.25, 0.75, 0.35, 1.0]

randomization:
  block_offset_m: {low: [0.08], high: [0.15]}
  block_direction_rad: {low: [-3.14159265], high: [3.14159265]}
  block_yaw_rad: {low: [-3.14159265], high: [3.14159265]}
  pusher_xy_m: {low: [-0.3, -0.3], high: [0.3, 0.3]}

success:
  coverage: 0.95
  target_x_m: 0.0
  target_y_m: 0.0
  target_yaw_rad: 0.785398163

cameras:
  - name: front
    width: 84
    height: 84
    fov_deg: 46
    position_m: [0.3, 0.0, 0.85]
    look_at_m: [0.03, 0.0, 0.0]

observations: [state, rgb, pointcloud]

pointcloud:
  frame: world
  crop: true
  crop_min_m: [-0.45, -0.45, 0.005]
  crop_max_m: [0.45, 0.45, 0.2]
  voxel_size_m: 0.005
  num_points: 256

demos: {episodes: 100, seed_start: 0}
validation: {episodes: 50, seed_start: 50000}
eval: {episodes: 50, seed_start: 100000}  # the test seeds (docs/protocol.md)
