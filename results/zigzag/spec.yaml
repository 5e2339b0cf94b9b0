# The resolved spec of zigzag (overrides applied, defaults filled in);
# 'sensecost run spec.yaml' in this folder reruns exactly these runs.
name: zigzag
description: Thesis Table 4.2 and Figures 4.4, 4.5 (zigzag1, zigzag2; deterministic
  and stochastic)
episodes: 10000
seeds: 20
root_seed: 0
max_steps: 100
gamma: 1.0
alpha: 0.1
epsilon:
  start: 1.0
  end: 0.0
  decay: linear
eval:
  every: 100
  episodes: 10
  final_episodes: 100
  trajectory_episodes: 10
envs:
- name: null
  id: zigzag1
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: zigzag1-stochastic
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: zigzag2
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: zigzag2-stochastic
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
agents:
  q:
    kind: q
    cost: 0.01
    cost_mode: skip_reward
    cost_in_q: false
    intermediate_updates: true
    tie_break: random
    precision: float64
    legacy_terminal_updates: false
    gamma: null
    alpha: null
    epsilon: null
  ours:
    kind: skip
    k_max: 7
    cost: 0.01
    cost_mode: skip_reward
    cost_in_q: false
    skip_bootstrap: q
    intermediate_updates: true
    skip_updates: chosen
    tie_break: random
    k_ties: random
    precision: float64
    legacy_terminal_updates: false
    gamma: null
    alpha: null
    epsilon: null
sweep: null
variants: null
report:
  title: 'ZigZag: Table 4.2, Figures 4.4 and 4.5'
  order: 2
  thesis_table: '4.2'
  claims:
  - faster-than-q
  - fewer-decisions
  - zero-immediately
  - stochastic-zigzag-fail
  - fig4.5-steps
  baseline: q
  method: ours
  envs: null
  rank: null
  obs_costs: null
