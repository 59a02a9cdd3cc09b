id: lift_cube/state/bc/seed0
task_path: /work/main/tasks/configs/lift_cube.yaml
task: lift_cube
obs: state
policy: bc
policy_kind: bc
policy_config: /work/main/baselines/configs/bc.yaml
set: [policy.horizon=8, policy.n_action_steps=4]
steps: 19000
train_seed: 0
base: ""
base_cell: ""
demos: lift_cube/state
demos_file: demos/lift_cube-state-n100-ae5e8bfe4d6721a8.h5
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
fingerprint: 22ce3a0ec8c47af5
