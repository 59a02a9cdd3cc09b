id: push_t/state/bc_replan8/seed4
task_path: /work/main/tasks/configs/push_t.yaml
task: push_t
obs: state
policy: bc_replan8
policy_kind: bc
policy_config: /work/main/baselines/configs/bc.yaml
set: [policy.horizon=8, policy.n_action_steps=8]
steps: 19000
train_seed: 4
base: ""
base_cell: ""
demos: push_t/state
demos_file: demos/push_t-state-n100-9e57d1c3604c7b9f.h5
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
fingerprint: 3aef74607712d496
