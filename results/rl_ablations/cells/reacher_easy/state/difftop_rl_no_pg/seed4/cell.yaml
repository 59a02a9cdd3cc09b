id: reacher_easy/state/difftop_rl_no_pg/seed4
task_path: /work/main/tasks/configs/reacher_easy.yaml
task: reacher_easy
obs: state
policy: difftop_rl_no_pg
policy_kind: difftop_rl
policy_config: /work/main/rl/configs/difftop_rl_no_pg.yaml
set: [rl.loop.action_repeat=4, rl.loop.eval_every=2500]
steps: 100000
train_seed: 4
base: ""
base_cell: ""
demos: ""
demos_file: ""
demos_episodes: 0
eval_split: test
eval_seed_start: 100000
eval_episodes: 10
validation_seed_start: 50000
validation_episodes: 50
validation_eval:
  every_steps: 0
  episodes: 10
stop_after_success_steps: 0
videos: 0
fingerprint: 77c937312701aea6
rl: true
