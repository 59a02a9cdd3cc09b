id: push_t/state/diffusion/seed3
task_path: /work/main/tasks/configs/push_t.yaml
task: push_t
obs: state
policy: diffusion
policy_kind: diffusion
policy_config: /work/main/baselines/configs/diffusion.yaml
set: [policy.horizon=8, policy.n_action_steps=4, policy.train.optimizer.grad_clip_norm=1.0]
steps: 100000
train_seed: 3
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
fingerprint: 7d5dfcbb0d9c4ca4
