# The resolved spec of temporl (overrides applied, defaults filled in);
# 'sensecost run spec.yaml' in this folder reruns exactly these runs.
name: temporl
description: TempoRL's tabular setting and metrics (normalised AUC, decisions, speed-up)
episodes: 10000
seeds: 100
root_seed: 0
max_steps: 100
gamma: 0.99
alpha: 0.5
epsilon:
  start: 1.0
  end: 0.0
  decay: linear
eval:
  every: 1
  episodes: 1
  final_episodes: 100
  trajectory_episodes: 10
envs:
- name: null
  id: temporl-cliff
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: temporl-bridge
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: temporl-zigzag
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
  temporl:
    kind: temporl
    k_max: 7
    tie_break: random
    k_ties: largest
    precision: float64
    legacy_terminal_updates: true
    gamma: null
    alpha: null
    epsilon: null
  temporl-rule:
    kind: temporl
    k_max: 7
    tie_break: random
    k_ties: random
    precision: float64
    legacy_terminal_updates: false
    gamma: null
    alpha: null
    epsilon: null
sweep: null
variants:
  linear: {}
  log:
    epsilon:
      start: 1.0
      end: 0.0
      decay: log
  const:
    epsilon:
      start: 0.1
      end: 0.1
      decay: const
report:
  title: TempoRL's setting
  order: 7
  thesis_table: null
  claims: []
  baseline: q
  method: ours
  envs: null
  rank: null
  obs_costs: null
