id: lift_cube/pointcloud/bc_2k/seed4
task_path: /work/main/tasks/configs/lift_cube.yaml
task: lift_cube
obs: pointcloud
policy: bc_2k
policy_kind: bc
policy_config: /work/main/baselines/configs/bc.yaml
set: [policy.horizon=8, policy.n_action_steps=4]
steps: 2000
train_seed: 4
base: ""
base_cell: ""
demos: lift_cube/pointcloud
demos_file: demos/lift_cube-pointcloud-n100-673671ac9f825e72.h5
demos_episodes: 100
eval_split: test
eval_seed_start: 100000
eval_episodes: 50
validation_seed_start: 50000
validation_episodes: 50
validation_eval:
  every_steps: 250
  episodes: 10
stop_after_success_steps: 0
videos: 1
fingerprint: 47bf83736fa3c14f
