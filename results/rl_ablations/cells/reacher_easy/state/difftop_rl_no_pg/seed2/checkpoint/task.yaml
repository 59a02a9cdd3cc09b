name: reacher_easy
class: reacher_easy
description: Put the fingertip of a two-link planar arm on a random target (DMC's reacher-easy).
horizon_steps: 1000
end_on_success_steps: 0
control_hz: 50.0
physics_hz: 500.0
solver_iterations: 50
gravity_mps2: 9.81
robot:
  kind: none
  actions: [shoulder, wrist]
  max_delta_pos_m: 0.02
  max_delta_yaw_rad: 0.2
  max_target_lead_m: 0.05
  workspace_min_m: [-0.35, -0.35, 0.0]
  workspace_max_m: [0.35, 0.35, 0.4]
  home_position_m: [0.0, 0.0, 0.25]
  home_yaw_rad: 0.0
  home_gripper: -1.0
  max_force_n: 200.0
  palm_size_m: [0.03, 0.14, 0.03]
  finger_size_m: [0.02, 0.012, 0.06]
  finger_travel_m: 0.045
  finger_force_n: 30.0
  finger_speed_mps: 0.25
  friction: 1.2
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
  - name: ground
    shape: box
    size_m: [0.625, 0.625, 0.02]
    radius_m: 0.02
    height_m: 0.04
    mesh: ""
    mesh_scale: 1.0
    parts:
      []
    mass_kg: 0.0
    friction: 0.8
    rolling_friction: 0.0
    spinning_friction: 0.0
    restitution: 0.0
    linear_damping: 0.0
    angular_damping: 0.0
    collision: false
    rgba: [0.35, 0.45, 0.55, 1.0]
    texture: ""
    position_m: [0.0, 0.0, -0.01]
    rpy_rad: [0.0, 0.0, 0.0]
  - name: target
    shape: sphere
    size_m: [0.04, 0.04, 0.04]
    radius_m: 0.05
    height_m: 0.04
    mesh: ""
    mesh_scale: 1.0
    parts:
      []
    mass_kg: 0.0
    friction: 0.8
    rolling_friction: 0.0
    spinning_friction: 0.0
    restitution: 0.0
    linear_damping: 0.0
    angular_damping: 0.0
    collision: false
    rgba: [0.9, 0.3, 0.3, 0.6]
    texture: ""
    position_m: [0.0, 0.0, 0.0]
    rpy_rad: [0.0, 0.0, 0.0]
  - name: arm
    shape: capsule
    size_m: [0.04, 0.04, 0.04]
    radius_m: 0.01
    height_m: 0.12
    mesh: ""
    mesh_scale: 1.0
    parts:
      []
    mass_kg: 0.0419
    friction: 0.8
    rolling_friction: 0.0
    spinning_friction: 0.0
    restitution: 0.0
    linear_damping: 0.0
    angular_damping: 0.0
    collision: true
    rgba: [0.7, 0.5, 0.3, 1.0]
    texture: ""
    position_m: [0.0, 0.0, 0.0]
    rpy_rad: [0.0, 0.0, 0.0]
  - name: hand
    shape: capsule
    size_m: [0.04, 0.04, 0.04]
    radius_m: 0.01
    height_m: 0.1
    mesh: ""
    mesh_scale: 1.0
    parts:
      []
    mass_kg: 0.0356
    friction: 0.8
    rolling_friction: 0.0
    spinning_friction: 0.0
    restitution: 0.0
    linear_damping: 0.0
    angular_damping: 0.0
    collision: true
    rgba: [0.7, 0.5, 0.3, 1.0]
    texture: ""
    position_m: [0.0, 0.0, 0.0]
    rpy_rad: [0.0, 0.0, 0.0]
  - name: finger
    shape: sphere
    size_m: [0.04, 0.04, 0.04]
    radius_m: 0.01
    height_m: 0.04
    mesh: ""
    mesh_scale: 1.0
    parts:
      []
    mass_kg: 0.0042
    friction: 0.8
    rolling_friction: 0.0
    spinning_friction: 0.0
    restitution: 0.0
    linear_damping: 0.0
    angular_damping: 0.0
    collision: true
    rgba: [0.9, 0.8, 0.2, 1.0]
    texture: ""
    position_m: [0.12, 0.0, 0.0]
    rpy_rad: [0.0, 0.0, 0.0]
randomization:
  shoulder_rad:
    low: [-3.141592653589793]
    high: [3.141592653589793]
  target_angle_rad:
    low: [0.0]
    high: [6.283185307179586]
  target_radius_m:
    low: [0.05]
    high: [0.2]
  wrist_rad:
    low: [-2.792526803190927]
    high: [2.792526803190927]
success:
  {}
metrics: [distance_m]
cameras:
  - name: top
    width: 84
    height: 84
    fov_deg: 45.0
    mount: world
    position_m: [0.0, 0.0, 0.75]
    look_at_m: [0.0, 0.0, 0.0]
    up: [0.0, 1.0, 0.0]
    near_m: 0.01
    far_m: 5.0
observations: [state, rgb, pointcloud]
pointcloud:
  frame: world
  cameras: []
  crop: true
  crop_min_m: [-0.3, -0.3, 0.003]
  crop_max_m: [0.3, 0.3, 0.1]
  voxel_size_m: 0.005
  num_points: 512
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
