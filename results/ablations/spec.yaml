# The resolved spec of ablations (overrides applied, defaults filled in);
# 'sensecost run spec.yaml' in this folder reruns exactly these runs.
name: ablations
description: One factor at a time from the thesis defaults, to explain Tables 4.1
  and 4.2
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
  id: cliff1
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: cliff1-stochastic
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: cliff2
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: cliff2-stochastic
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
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
variants:
  thesis: {}
  gamma0.99:
    gamma: 0.99
  alpha0.5:
    alpha: 0.5
  tie-first:
    agents.*.tie_break: first
  observed-only:
    agents.*.intermediate_updates: false
  legacy:
    agents.*.legacy_terminal_updates: true
  alpha0.5-legacy:
    alpha: 0.5
    agents.*.legacy_terminal_updates: true
  temporl-code:
    alpha: 0.5
    gamma: 0.99
    agents.*.legacy_terminal_updates: true
report:
  title: 'Why the numbers differ: one factor at a time'
  order: 5
  thesis_table:
  - '4.1'
  - '4.2'
  claims:
  - faster-than-q
  - fewer-decisions
  - zero-immediately
  - stochastic-zigzag-fail
  baseline: q
  method: ours
  envs: null
  rank: null
  obs_costs: null
