id: cartpole_swingup/state/difftop_rl_pg_episode/seed3
task_path: /work/main/tasks/configs/cartpole_swingup.yaml
task: cartpole_swingup
obs: state
policy: difftop_rl_pg_episode
policy_kind: difftop_rl
policy_config: /work/main/rl/configs/difftop_rl_pg_episode.yaml
set: [rl.loop.action_repeat=8, rl.loop.eval_every=2500]
steps: 100000
train_seed: 3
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
fingerprint: 9ab41896a5504cb8
rl: true
