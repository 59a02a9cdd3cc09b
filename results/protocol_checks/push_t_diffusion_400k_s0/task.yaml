name: push_t
class: push_t
description: Push a T-shaped block with a round pusher until it covers the green target footprint (coverage >= 0.95).
horizon_steps: 300
end_on_success_steps: 1
control_hz: 10.0
physics_hz: 240.0
solver_iterations: 20
gravity_mps2: 9.81
robot:
  kind: pusher
  actions: [x, y]
  max_delta_pos_m: 0.025
  max_delta_yaw_rad: 0.2
  max_target_lead_m: 0.05
  workspace_min_m: [-0.35, -0.35, 0.0]
  workspace_max_m: [0.35, 0.35, 0.2]
  home_position_m: [0.0, -0.3, 0.004]
  home_yaw_rad: 0.0
  home_gripper: -1.0
  max_force_n: 200.0
  palm_size_m: [0.03, 0.14, 0.03]
  finger_size_m: [0.02, 0.012, 0.06]
  finger_travel_m: 0.045
  finger_force_n: 30.0
  finger_speed_mps: 0.25
  friction: 0.5
  palm_mass_kg: 0.4
  finger_mass_kg: 0.05
  pusher_radius_m: 0.012
  pusher_height_m: 0.12
  pusher_mass_kg: 0.3
  base_position_m: [-0.5, 0.0, 0.0]
  base_yaw_rad: 0.0
  rgba: [0.25, 0.27, 0.3, 1.0]
  finger_rgba: [0.85, 0.55, 0.15, 1.0]
objects:
  - name: table
    shape: box
    size_m: [1.0, 1.0, 0.05]
    radius_m: 0.02
    height_m: 0.04
    mesh: ""
    mesh_scale: 1.0
    parts:
      []
    mass_kg: 0.0
    friction: 1.0
    rolling_friction: 0.0
    spinning_friction: 0.0
    restitution: 0.0
    linear_damping: 0.0
    angular_damping: 0.0
    collision: true
    rgba: [0.78, 0.74, 0.68, 1.0]
    texture: ""
    position_m: [0.0, 0.0, -0.025]
    rpy_rad: [0.0, 0.0, 0.0]
  - name: block
    shape: compound
    size_m: [0.04, 0.04, 0.04]
    radius_m: 0.02
    height_m: 0.04
    mesh: ""
    mesh_scale: 1.0
    parts:
      - shape: box
        size_m: [0.2, 0.05, 0.03]
        radius_m: 0.02
        height_m: 0.04
        position_m: [0.0, 0.042857142857, 0.0]
        rpy_rad: [0.0, 0.0, 0.0]
      - shape: box
        size_m: [0.05, 0.15, 0.03]
        radius_m: 0.02
        height_m: 0.04
        position_m: [0.0, -0.057142857143, 0.0]
        rpy_rad: [0.0, 0.0, 0.0]
    mass_kg: 0.3
    friction: 0.5
    rolling_friction: 0.0
    spinning_friction: 0.0
    restitution: 0.0
    linear_damping: 0.5
    angular_damping: 0.5
    collision: true
    rgba: [0.45, 0.52, 0.62, 1.0]
    texture: ""
    position_m: [0.0, 0.0, 0.0]
    rpy_rad: [0.0, 0.0, 0.0]
  - name: goal
    shape: compound
    size_m: [0.04, 0.04, 0.04]
    radius_m: 0.02
    height_m: 0.04
    mesh: ""
    mesh_scale: 1.0
    parts:
      - shape: box
        size_m: [0.2, 0.05, 0.001]
        radius_m: 0.02
        height_m: 0.04
        position_m: [0.0, 0.042857142857, 0.0]
        rpy_rad: [0.0, 0.0, 0.0]
      - shape: box
        size_m: [0.05, 0.15, 0.001]
        radius_m: 0.02
        height_m: 0.04
        position_m: [0.0, -0.057142857143, 0.0]
        rpy_rad: [0.0, 0.0, 0.0]
    mass_kg: 0.0
    friction: 0.8
    rolling_friction: 0.0
    spinning_friction: 0.0
    restitution: 0.0
    linear_damping: 0.0
    angular_damping: 0.0
    collision: false
    rgba: [0.25, 0.75, 0.35, 1.0]
    texture: ""
    position_m: [0.0, 0.0, 5e-04]
    rpy_rad: [0.0, 0.0, 0.0]
randomization:
  block_direction_rad:
    low: [-3.14159265]
    high: [3.14159265]
  block_offset_m:
    low: [0.08]
    high: [0.15]
  block_yaw_rad:
    low: [-3.14159265]
    high: [3.14159265]
  pusher_xy_m:
    low: [-0.3, -0.3]
    high: [0.3, 0.3]
success:
  coverage: 0.95
  target_x_m: 0.0
  target_y_m: 0.0
  target_yaw_rad: 0.785398163
metrics: [coverage, position_error_m, yaw_error_rad]
cameras:
  - name: front
    width: 84
    height: 84
    fov_deg: 46.0
    mount: world
    position_m: [0.3, 0.0, 0.85]
    look_at_m: [0.03, 0.0, 0.0]
    up: [0.0, 0.0, 1.0]
    near_m: 0.01
    far_m: 5.0
observations: [state, rgb, pointcloud]
pointcloud:
  frame: world
  cameras: []
  crop: true
  crop_min_m: [-0.45, -0.45, 0.005]
  crop_max_m: [0.45, 0.45, 0.2]
  voxel_size_m: 0.005
  num_points: 256
  color: false
  max_depth_m: 2.0
demos:
  episodes: 100
  seed_start: 0
validation:
  episodes: 50
  seed_start: 50000
eval:
  episodes: 50
  seed_start: 100000
