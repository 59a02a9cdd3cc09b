# reacher_easy: DeepMind Control's reacher-easy (dm_control suite/reacher.py, reacher.xml) in Bullet: put
# the fingertip of a two-link planar arm on a random target. No gripper: the task applies the actions
# (the two joint torques, 0.05 N m at 1) itself (robot kind none). DMC's timing: 1000 control steps of
# 0.02 s (20 s). TD-MPC's action repeat 4 is the agent's business: 250 decisions an episode.
# reacher-hard is this file with the target's radius_m 0.015 (a `base: reacher_easy` variant).
name: reacher_easy
description: Put the fingertip of a two-link planar arm on a random target (DMC's reacher-easy).
horizon_steps: 1000
control_hz: 50
physics_hz: 500
solver_iterations: 50

robot:
  kind: none
  actions: [shoulder, wrist]

objects:
  - name: ground
    shape: box
    size_m: [0.625, 0.625, 0.02]
    position_m: [0.0, 0.0, -0.01]
    rgba: [0.35, 0.45, 0.55, 1.0]
    collision: false
  - name: target  # its radius is the target size (DMC's easy: 0.05; hard: 0.015)
    shape: sphere
    radius_m: 0.05
    rgba: [0.9, 0.3, 0.3, 0.6]
    collision: false
  - name: arm  # shoulder to wrist
    shape: capsule
    radius_m: 0.01
    height_m: 0.12
    mass_kg: 0.0419
    rgba: [0.7, 0.5, 0.3, 1.0]
  - name: hand  # from the wrist
    shape: capsule
    radius_m: 0.01
    height_m: 0.1
    mass_kg: 0.0356
    rgba: [0.7, 0.5, 0.3, 1.0]
  - name: finger  # the fingertip, position_m[0] from the wrist along the hand
    shape: sphere
    radius_m: 0.01
    mass_kg: 0.0042
    position_m: [0.12, 0.0, 0.0]
    rgba: [0.9, 0.8, 0.2, 1.0]

cameras:
  - name: top
    width: 84
    height: 84
    fov_deg: 45
    position_m: [0.0, 0.0, 0.75]
    look_at_m: [0.0, 0.0, 0.0]
    up: [0.0, 1.0, 0.0]

observations: [state, rgb, pointcloud]

pointcloud:
  frame: world
  crop: true
  crop_min_m: [-0.3, -0.3, 0.003]
  crop_max_m: [0.3, 0.3, 0.1]
  voxel_size_m: 0.005
  num_points: 512

demos: {episodes: 100, seed_start: 0}
validation: {episodes: 50, seed_start: 50000}
eval: {episodes: 50, seed_start: 100000}  # the test seeds (docs/protocol.md)
