# lift_cube_large: a variant of lift_cube made only of this file (docs/adding_a_task.md). Same class,
# a larger and heavier cube in a smaller region off to one side of the table, a camera from the side,
# a lower lift. Everything not written here takes the schema's or the class's default
# (`difftop config --task lift_cube_large` prints the resolved config).
name: lift_cube_large
class: lift_cube
description: Grasp a 6 cm cube in the front-right corner of the table and lift it 8 cm.
horizon_steps: 60

robot:
  home_position_m: [0.0, 0.0, 0.22]

objects:
  - name: table
    shape: box
    size_m: [1.0, 1.0, 0.05]
    position_m: [0.0, 0.0, -0.025]
    rgba: [0.78, 0.74, 0.68, 1.0]
    friction: 1.0
  - name: cube
    shape: box
    size_m: [0.06, 0.06, 0.06]
    mass_kg: 0.15
    friction: 1.0
    rgba: [0.15, 0.35, 0.85, 1.0]

randomization:
  cube_xy_m: {low: [0.08, -0.2], high: [0.18, -0.1]}
  cube_yaw_rad: {low: [-0.5], high: [0.5]}

success:
  lift_height_m: 0.08

cameras:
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

demos: {episodes: 50, seed_start: 0}
eval: {episodes: 50, seed_start: 200000}
