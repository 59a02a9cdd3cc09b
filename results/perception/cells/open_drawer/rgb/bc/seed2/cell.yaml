id: open_drawer/rgb/bc/seed2
task_path: /work/main/tasks/configs/open_drawer.yaml
task: open_drawer
obs: rgb
policy: bc
policy_kind: bc
policy_config: /work/main/baselines/configs/bc.yaml
set: [policy.horizon=8, policy.n_action_steps=4]
steps: 5000
train_seed: 2
base: ""
base_cell: ""
demos: open_drawer/rgb
demos_file: demos/open_drawer-rgb-n100-67b599d5cb82a7d7.h5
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
fingerprint: c24e69fd903ae341
