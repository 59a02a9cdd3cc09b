id: stack_cube/state/bc_replan8/seed0
task_path: /work/main/tasks/configs/stack_cube.yaml
task: stack_cube
obs: state
policy: bc_replan8
policy_kind: bc
policy_config: /work/main/baselines/configs/bc.yaml
set: [policy.horizon=8, policy.n_action_steps=8]
steps: 19000
train_seed: 0
base: ""
base_cell: ""
demos: stack_cube/state
demos_file: demos/stack_cube-state-n100-8d0b622eb5a21780.h5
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
fingerprint: 2a3b153d398fcb19
