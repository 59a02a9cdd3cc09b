id: open_drawer/state/diffusion/seed1
task_path: /work/main/tasks/configs/open_drawer.yaml
task: open_drawer
obs: state
policy: diffusion
policy_kind: diffusion
policy_config: /work/main/baselines/configs/diffusion.yaml
set: [policy.horizon=8, policy.n_action_steps=4, policy.train.optimizer.grad_clip_norm=1.0]
steps: 25000
train_seed: 1
base: ""
base_cell: ""
demos: open_drawer/state
demos_file: demos/open_drawer-state-n100-8756ae83e529f35d.h5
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
fingerprint: 5a2536d2ca6de687
