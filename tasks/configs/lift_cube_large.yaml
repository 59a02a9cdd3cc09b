# lift_cube_large: a variant of lift_cube made only of this file (docs/adding_a_task.md, "Variants"). It
# inherits everything from lift_cube (`base:`) and states only what differs: a larger and heavier cube in
# a smaller region off to one side of the table, a camera from the side instead of the front one, a lower
# lift, a smaller point-cloud crop, fewer demonstrations and other evaluation seeds.
# `difftop config --task lift_cube_large` prints the merged, resolved config.
base: lift_cube
name: lift_cube_large
description: Grasp a 6 cm cube in the front-right corner of the table and lift it 8 cm.

robot:
  home_position_m: [0.0, 0.0, 0.22]

objects:  # merged by name: only the cube changes
  - name: cube
    size_m: [0.06, 0.06, 0.06]
    mass_kg: 0.15
    rgba: [0.15, 0.35, 0.85, 1.0]

randomization:
  cube_xy_m: {low: [0.08, -0.2], high: [0.18, -0.1]}
  cube_yaw_rad: {low: [-0.5], high: [0.5]}

success:
  lift_height_m: 0.08

cameras: !replace  # the side camera replaces lift_cube's front one (a list merged by name would add it)
  - name: side
    width: 96
    height: 72
    fov_deg: 45
    position_m: [0.15, -0.6, 0.4]
    look_at_m: [0.1, -0.1, 0.05]

pointcloud:
  crop_min_m: [-0.1, -0.35, 0.005]
  crop_max_m: [0.35, 0.1, 0.4]
  num_points: 256

demos: {episodes: 50}
eval: {seed_start: 200000}
