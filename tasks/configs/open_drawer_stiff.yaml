# open_drawer_stiff: open_drawer with a stiffer drawer slide (docs/adding_a_task.md, "Variants"). The
# drawer's joint friction is raised, both its nominal value (merged into the drawer by name) and the range
# each episode samples it from (randomization.joint_friction_n replaces the nominal value in the scene).
base: open_drawer
name: open_drawer_stiff
objects: [{name: drawer, joint: {friction_n: 8.0}}]
randomization: {joint_friction_n: {low: [6.0], high: [10.0]}}
