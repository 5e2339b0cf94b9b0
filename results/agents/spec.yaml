# The resolved spec of agents (overrides applied, defaults filled in);
# 'sensecost run spec.yaml' in this folder reruns exactly these runs.
name: agents
description: All agents on the thesis maps (decisions, observations, costed return,
  speed)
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
    cost_mode: observation_cost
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
    cost_mode: observation_cost
    cost_in_q: true
    skip_bootstrap: j_greedy
    intermediate_updates: true
    skip_updates: chosen
    tie_break: random
    k_ties: random
    precision: float64
    legacy_terminal_updates: false
    gamma: null
    alpha: null
    epsilon: null
  temporl:
    kind: temporl
    k_max: 7
    tie_break: random
    k_ties: random
    precision: float64
    legacy_terminal_updates: false
    gamma: null
    alpha: null
    epsilon: null
  fixed2:
    kind: fixed
    k: 2
    cost: 0.01
    cost_mode: observation_cost
    cost_in_q: true
    intermediate_updates: true
    tie_break: random
    precision: float64
    legacy_terminal_updates: false
    gamma: null
    alpha: null
    epsilon: null
  fixed4:
    kind: fixed
    k: 4
    cost: 0.01
    cost_mode: observation_cost
    cost_in_q: true
    intermediate_updates: true
    tie_break: random
    precision: float64
    legacy_terminal_updates: false
    gamma: null
    alpha: null
    epsilon: null
  fixed7:
    kind: fixed
    k: 7
    cost: 0.01
    cost_mode: observation_cost
    cost_in_q: true
    intermediate_updates: true
    tie_break: random
    precision: float64
    legacy_terminal_updates: false
    gamma: null
    alpha: null
    epsilon: null
  amrl:
    kind: amrl
    tie_break: random
    obs_cost: 0.01
    gamma: null
    alpha: null
    epsilon: null
sweep: null
variants:
  thesis: {}
  gamma0.99:
    gamma: 0.99
report:
  title: All agents on the thesis' maps
  order: 6
  thesis_table: null
  claims:
  - faster-than-q
  - fewer-decisions
  baseline: q
  method: ours
  envs: null
  rank: null
  obs_costs: null
