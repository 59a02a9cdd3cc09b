id: open_drawer/pointcloud/bc/seed2
task_path: /work/main/tasks/configs/open_drawer.yaml
task: open_drawer
obs: pointcloud
policy: bc
policy_kind: bc
policy_config: /work/main/baselines/configs/bc.yaml
set: [policy.horizon=8, policy.n_action_steps=4]
steps: 5000
train_seed: 2
base: ""
base_cell: ""
demos: open_drawer/pointcloud
demos_file: demos/open_drawer-pointcloud-n100-d98ab38fbf709c79.h5
demos_episodes: 100
eval_split: test
eval_seed_start: 100000
eval_episodes: 50
validation_seed_start: 50000
validation_episodes: 50
validation_eval:
  every_steps: 1000
  episodes: 10
stop_after_success_steps: 0
videos: 1
fingerprint: 1ba4c7fe8c9f5084
