# The resolved spec of atm (overrides applied, defaults filled in);
# 'sensecost run spec.yaml' in this folder reruns exactly these runs.
name: atm
description: Act-Then-Measure beside Q-learning, the skip agent and AMRL, against
  the measure-each-step and macro optima
episodes: 10000
seeds: 20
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
  amrl:
    kind: amrl
    tie_break: random
    obs_cost: 0.01
    gamma: null
    alpha: null
    epsilon: null
  atm:
    kind: atm
    k_max: 7
    tie_break: random
    obs_cost: 0.01
    planning_steps: 25
    model_visits: 50
    gamma: null
    alpha: null
    epsilon: null
sweep: null
variants: null
report:
  title: Act-Then-Measure and the measure-each-step optimum
  order: 9
  thesis_table: null
  claims: []
  baseline: q
  method: ours
  envs: null
  rank: null
  obs_costs: null
