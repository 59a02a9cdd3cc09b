id: peg_insertion/state/bc_replan8/seed3
task_path: /work/main/tasks/configs/peg_insertion.yaml
task: peg_insertion
obs: state
policy: bc_replan8
policy_kind: bc
policy_config: /work/main/baselines/configs/bc.yaml
set: [policy.horizon=8, policy.n_action_steps=8]
steps: 19000
train_seed: 3
base: ""
base_cell: ""
demos: peg_insertion/state
demos_file: demos/peg_insertion-state-n1000-73fc1e22aadbf890.h5
demos_episodes: 1000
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
fingerprint: fff51a476cb4c32f
