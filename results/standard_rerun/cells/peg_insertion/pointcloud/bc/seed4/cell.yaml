id: peg_insertion/pointcloud/bc/seed4
task_path: /work/main/tasks/configs/peg_insertion.yaml
task: peg_insertion
obs: pointcloud
policy: bc
policy_kind: bc
policy_config: /work/main/baselines/configs/bc.yaml
set: [policy.horizon=8, policy.n_action_steps=4]
steps: 600
train_seed: 4
base: ""
base_cell: ""
demos: peg_insertion/pointcloud
demos_file: demos/peg_insertion-pointcloud-n100-545306d054e054aa.h5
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
videos: 2
fingerprint: 38f636c689c68f22
