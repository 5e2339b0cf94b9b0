# Thesis Figure 4.6b: the largest skip k_max on cliff2; k_max 1 is the no-skip baseline.
# The reading is stated explicitly (the thesis' literal one: eq. 3.1's +c on every step not
# observed, Q learning extrinsic rewards, J bootstrapping from max_a Q), so that a change of
# the package's defaults never changes this experiment's numbers (docs/readings.md).
name: cliff2_kmax
description: Thesis Figure 4.6b (maximum number of skips on cliff2)
episodes: 10000
seeds: 20
root_seed: 0
max_steps: 100
gamma: 1.0
alpha: 0.1
epsilon: {start: 1.0, end: 0.0}
eval: {every: 100, episodes: 10, final_episodes: 100}
envs: [cliff2, cliff2-stochastic]
agents:
  ours: {kind: skip, k_max: 7, cost: 0.01, cost_mode: skip_reward, cost_in_q: false,
         skip_bootstrap: q, legacy_terminal_updates: false}
sweep:
  agents.ours.k_max: [1, 3, 5, 7, 10]
report:
  title: "Figure 4.6b: the maximum skip k_max"
  order: 4
  baseline: null
  claims: [kmax-faster]
