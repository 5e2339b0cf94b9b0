# The resolved spec of cliff2_cost (overrides applied, defaults filled in);
# 'sensecost run spec.yaml' in this folder reruns exactly these runs.
name: cliff2_cost
description: Thesis Figure 4.6a (intrinsic reward c on cliff2)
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
sweep:
  agents.ours.cost:
  - 0
  - 0.001
  - 0.01
  - 0.05
  - 0.1
variants: null
report:
  title: 'Figure 4.6a: the intrinsic reward c'
  order: 3
  thesis_table: null
  claims:
  - cost-speed-not-final
  baseline: q
  method: ours
  envs: null
  rank: null
  obs_costs: null
