# Why the thesis' numbers come out as they do: the eight thesis maps and both agents,
# varying one factor at a time from the thesis defaults
# (docs/design.md#agents-and-update-rules), plus the settings of TempoRL's public tabular
# code, which the thesis' setup follows.
name: ablations
description: One factor at a time from the thesis defaults, to explain Tables 4.1 and 4.2
episodes: 10000
seeds: 20
root_seed: 0
max_steps: 100
gamma: 1.0
alpha: 0.1
epsilon: {start: 1.0, end: 0.0}
eval: {every: 100, episodes: 10, final_episodes: 100}
envs: [cliff1, cliff1-stochastic, cliff2, cliff2-stochastic,
       zigzag1, zigzag1-stochastic, zigzag2, zigzag2-stochastic]
agents:   # the thesis' literal reading, stated (docs/readings.md)
  q:    {kind: q, cost: 0.01, cost_mode: skip_reward, cost_in_q: false}
  ours: {kind: skip, k_max: 7, cost: 0.01, cost_mode: skip_reward, cost_in_q: false,
         skip_bootstrap: q}
variants:
  thesis: {}
  gamma0.99: {gamma: 0.99}
  alpha0.5: {alpha: 0.5}
  tie-first: {agents.*.tie_break: first}
  observed-only: {agents.*.intermediate_updates: false}
  legacy: {agents.*.legacy_terminal_updates: true}
  alpha0.5-legacy: {alpha: 0.5, agents.*.legacy_terminal_updates: true}
  temporl-code: {alpha: 0.5, gamma: 0.99, agents.*.legacy_terminal_updates: true}
report:
  title: "Why the numbers differ: one factor at a time"
  order: 5
  thesis_table: ["4.1", "4.2"]
  claims: [faster-than-q, fewer-decisions, zero-immediately, stochastic-zigzag-fail]
