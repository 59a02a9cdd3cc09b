# cartpole_swingup: DeepMind Control's cartpole-swingup (dm_control suite/cartpole.py, cartpole.xml) in
# Bullet: swing a pole up from hanging down by pushing its cart along a rail, and balance it centred.
# No gripper: the task applies the action (the force on the cart, 10 N at 1) itself (robot kind none).
# DMC's timing: 1000 control steps of 0.01 s (10 s). TD-MPC's action repeat 8 is the agent's business:
# it sends each action for 8 of these steps, 125 decisions an episode (docs/rewards.md).
name: cartpole_swingup
description: Swing a pole up from hanging down by pushing its cart, and balance it upright and centred.
horizon_steps: 1000
control_hz: 100
physics_hz: 1000
solver_iterations: 50

robot:
  kind: none
  actions: [force]

objects:
  - name: floor
    shape: box
    size_m: [8.0, 8.0, 0.05]
    position_m: [0.0, 0.0, -0.025]
    rgba: [0.45, 0.5, 0.55, 1.0]
    collision: false
  - name: rail  # its length is the cart's travel: +-1.8 m
    shape: capsule
    radius_m: 0.02
    height_m: 3.6
    position_m: [0.0, 0.0, 1.0]
    rpy_rad: [0.0, 1.5707963267948966, 0.0]
    rgba: [0.3, 0.3, 0.35, 1.0]
    collision: false
  - name: cart
    shape: box
    size_m: [0.4, 0.3, 0.2]
    mass_kg: 1.0
    rgba: [0.7, 0.5, 0.3, 1.0]
  - name: pole  # from the hinge up: its centre of mass 0.5 m above the hinge
    shape: capsule
    radius_m: 0.045
    height_m: 1.0
    mass_kg: 0.1
    rgba: [0.8, 0.6, 0.4, 1.0]

success:
  cart_range_m: 0.25
  angle_cosine: 0.995

cameras:
  - name: front
    width: 84
    height: 84
    fov_deg: 45
    position_m: [0.0, -4.0, 1.0]
    look_at_m: [0.0, 0.0, 1.0]
    far_m: 8.0

observations: [state, rgb, pointcloud]

pointcloud:
  frame: world
  crop: true
  crop_min_m: [-2.5, -1.0, 0.05]
  crop_max_m: [2.5, 1.0, 2.6]
  voxel_size_m: 0.02
  num_points: 512
  max_depth_m: 4.6  # the camera is 4 m from the rail

demos: {episodes: 100, seed_start: 0}
validation: {episodes: 50, seed_start: 50000}
eval: {episodes: 50, seed_start: 100000}  # the test seeds (docs/protocol.md)
