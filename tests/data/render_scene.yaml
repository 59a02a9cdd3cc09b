# A lift_cube variant for the renderer-vs-ray-cast test (tests/envs/env_render_test.cc): boxes, a static
# mesh and the gripper (lowered so that it fills part of the view), seen from an oblique camera.
name: render_scene
class: lift_cube
horizon_steps: 5
robot:
  home_position_m: [0.05, 0.02, 0.09]
  home_yaw_rad: 0.4
objects:
  - {name: table, shape: box, size_m: [1.0, 1.0, 0.05], position_m: [0.0, 0.0, -0.025], rgba: [0.8, 0.8, 0.8, 1.0]}
  - {name: cube, shape: box, size_m: [0.04, 0.04, 0.04], mass_kg: 0.1, rgba: [0.9, 0.1, 0.1, 1.0]}
  - {name: block, shape: box, size_m: [0.06, 0.03, 0.05], position_m: [-0.08, 0.09, 0.025], rpy_rad: [0, 0, 0.7],
     rgba: [0.1, 0.3, 0.9, 1.0]}
  - {name: mug, shape: mesh, mesh: meshes/mug.obj, position_m: [0.1, -0.08, 0.0], rgba: [0.2, 0.8, 0.3, 1.0]}
randomization:
  cube_xy_m: {low: [-0.03, -0.03], high: [0.03, 0.03]}
cameras:
  - {name: oblique, width: 128, height: 128, fov_deg: 60, position_m: [0.35, -0.3, 0.35], look_at_m: [0.0, 0.0, 0.04]}
