id: lift_cube/state/diffusion_lr3e-4/seed1
task_path: /work/main/tasks/configs/lift_cube.yaml
task: lift_cube
obs: state
policy: diffusion_lr3e-4
policy_kind: diffusion
policy_config: /work/main/baselines/configs/diffusion.yaml
set: [policy.horizon=8, policy.n_action_steps=4, policy.train.optimizer.lr=3.0e-4]
steps: 12000
train_seed: 1
base: ""
base_cell: ""
demos: lift_cube/state
demos_file: demos/lift_cube-state-n100-ae5e8bfe4d6721a8.h5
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
fingerprint: b05d7543a604c28f
