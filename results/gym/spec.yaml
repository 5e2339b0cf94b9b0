# The resolved spec of gym (overrides applied, defaults filled in);
# 'sensecost run spec.yaml' in this folder reruns exactly these runs.
name: gym
description: Gymnasium toy-text envs (FrozenLake 4x4 and 8x8, CliffWalking, Taxi)
episodes: 10000
seeds: 10
root_seed: 0
max_steps: 100
gamma: 0.99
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
- name: frozenlake4x4
  id: FrozenLake-v1
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: frozenlake8x8
  id: FrozenLake-v1
  map: null
  slip: null
  slip_to: null
  max_steps: 200
  gym_kwargs:
    map_name: 8x8
- name: cliffwalking
  id: CliffWalking-v1
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: taxi
  id: Taxi-v4
  map: null
  slip: null
  slip_to: null
  max_steps: 200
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
  amrl:
    kind: amrl
    tie_break: random
    obs_cost: 0.01
    gamma: null
    alpha: null
    epsilon: null
sweep: null
variants: null
report:
  title: Gymnasium's toy-text envs
  order: 8
  thesis_table: null
  claims:
  - faster-than-q
  - fewer-decisions
  baseline: q
  method: ours
  envs: null
  rank: null
  obs_costs: null
