id: stack_cube/state/diffusion_lr1e-4/seed0
task_path: /work/main/tasks/configs/stack_cube.yaml
task: stack_cube
obs: state
policy: diffusion_lr1e-4
policy_kind: diffusion
policy_config: /work/main/baselines/configs/diffusion.yaml
set: [policy.horizon=8, policy.n_action_steps=4, policy.train.optimizer.lr=1.0e-4]
steps: 12000
train_seed: 0
base: ""
base_cell: ""
demos: stack_cube/state
demos_file: demos/stack_cube-state-n100-8d0b622eb5a21780.h5
demos_episodes: 100
eval_split: validation
eval_seed_start: 50000
eval_episodes: 20
validation_seed_start: 50000
validation_episodes: 50
validation_eval:
  every_steps: 1000
  episodes: 20
stop_after_success_steps: 0
videos: 0
fingerprint: d41f399bb98b4eb8
