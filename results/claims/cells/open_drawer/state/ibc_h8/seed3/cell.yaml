id: open_drawer/state/ibc_h8/seed3
task_path: /work/wt-claims/tasks/configs/open_drawer.yaml
task: open_drawer
obs: state
policy: ibc_h8
policy_kind: ibc
policy_config: /work/wt-claims/tasks/suites/configs/ibc_dfo2048.yaml
set: [policy.horizon=8, policy.n_action_steps=4]
steps: 10000
train_seed: 3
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
videos: 1
fingerprint: e518c13afa46f67b
