# The resolved spec of cliff2_kmax (overrides applied, defaults filled in);
# 'sensecost run spec.yaml' in this folder reruns exactly these runs.
name: cliff2_kmax
description: Thesis Figure 4.6b (maximum number of skips on cliff2)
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
  agents.ours.k_max:
  - 1
  - 3
  - 5
  - 7
  - 10
variants: null
report:
  title: 'Figure 4.6b: the maximum skip k_max'
  order: 4
  thesis_table: null
  claims:
  - kmax-faster
  baseline: null
  method: ours
  envs: null
  rank: null
  obs_costs: null
