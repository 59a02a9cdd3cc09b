# open_drawer: grasp the handle of a drawer and pull it open to 90% of its 18 cm slide.
#
# Frames. The cabinet's frame K sits at the centre of its footprint on the table, x out of its front.
# The drawer's frame D is K raised by 6.5 cm while the drawer is closed (the joint's zero); the drawer
# slides along K's x. The task keeps the drawer's nominal pose relative to the cabinet when it moves the
# cabinet. The drawer's last part is the grip of its handle: the bar the expert grasps.
name: open_drawer
description: Grasp the handle of a drawer (a prismatic joint with friction) and pull it 90% open.
horizon_steps: 50
control_hz: 10
physics_hz: 240
solver_iterations: 50

robot:
  kind: gripper
  actions: [x, y, z, yaw, gripper]
  max_delta_pos_m: 0.02
  max_delta_yaw_rad: 0.2
  # Fingers close along the drawer's axis, so the gripper starts turned a quarter turn.
  home_position_m: [0.0, 0.0, 0.22]
  home_yaw_rad: 1.5708

objects:
  - name: table
    shape: box
    size_m: [1.0, 1.0, 0.05]
    position_m: [0.0, 0.0, -0.025]
    rgba: [0.78, 0.74, 0.68, 1.0]
    friction: 1.0
  # A static box open at the front: inner opening 0.24 (y) x 0.11 (z), walls 1 cm thick.
  - name: cabinet
    shape: compound
    parts:
      - {shape: box, size_m: [0.22, 0.26, 0.01], position_m: [0.0, 0.0, 0.005]}     # bottom
      - {shape: box, size_m: [0.22, 0.26, 0.01], position_m: [0.0, 0.0, 0.125]}     # top
      - {shape: box, size_m: [0.22, 0.01, 0.11], position_m: [0.0, 0.125, 0.065]}   # left side
      - {shape: box, size_m: [0.22, 0.01, 0.11], position_m: [0.0, -0.125, 0.065]}  # right side
      - {shape: box, size_m: [0.01, 0.24, 0.11], position_m: [-0.105, 0.0, 0.065]}  # back
    position_m: [-0.12, 0.0, 0.0]
    rgba: [0.55, 0.4, 0.28, 1.0]
    friction: 0.8
  # A tray with a front panel (its face at x = 0.122 in K) and a bar handle standing 4 cm proud.
  - name: drawer
    shape: compound
    parts:
      - {shape: box, size_m: [0.19, 0.226, 0.008], position_m: [0.005, 0.0, -0.047]}   # tray bottom
      - {shape: box, size_m: [0.19, 0.008, 0.06], position_m: [0.005, 0.109, -0.013]}  # tray left
      - {shape: box, size_m: [0.19, 0.008, 0.06], position_m: [0.005, -0.109, -0.013]} # tray right
      - {shape: box, size_m: [0.008, 0.226, 0.06], position_m: [-0.094, 0.0, -0.013]}  # tray back
      - {shape: box, size_m: [0.012, 0.25, 0.104], position_m: [0.116, 0.0, -0.001]}   # front panel
      - {shape: box, size_m: [0.04, 0.012, 0.012], position_m: [0.142, 0.05, 0.03]}    # handle post
      - {shape: box, size_m: [0.04, 0.012, 0.012], position_m: [0.142, -0.05, 0.03]}   # handle post
      - {shape: box, size_m: [0.012, 0.112, 0.012], position_m: [0.168, 0.0, 0.03]}    # handle grip
    mass_kg: 0.5
    friction: 1.0
    position_m: [-0.12, 0.0, 0.065]
    rgba: [0.9, 0.78, 0.55, 1.0]
    joint:
      type: prismatic
      parent: cabinet
      axis: [1.0, 0.0, 0.0]
      lower_m: 0.0
      upper_m: 0.18
      friction_n: 4.0  # nominal; each episode samples randomization.joint_friction_n instead

randomization:
  cabinet_xy_m: {low: [-0.16, -0.08], high: [-0.08, 0.08]}
  cabinet_yaw_rad: {low: [-0.35], high: [0.35]}
  joint_friction_n: {low: [2.0], high: [6.0]}

success:
  open_fraction: 0.9

cameras:
  - name: front
    width: 84
    height: 84
    fov_deg: 50
    position_m: [0.45, 0.35, 0.55]
    look_at_m: [0.02, 0.02, 0.06]

observations: [state, rgb, pointcloud]

pointcloud:
  frame: world
  crop: true
  crop_min_m: [-0.35, -0.35, 0.005]
  crop_max_m: [0.4, 0.35, 0.4]
  voxel_size_m: 0.005
  num_points: 512

demos: {episodes: 100, seed_start: 0}
validation: {episodes: 50, seed_start: 50000}
eval: {episodes: 50, seed_start: 100000}  # the test seeds (docs/protocol.md)
