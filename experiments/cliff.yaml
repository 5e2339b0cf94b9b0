# Thesis Table 4.1 and Figures 4.2 and 4.3: Q-learning against the skip agent on the
# cliff maps, deterministic and stochastic. Every value is the thesis'
# (docs/design.md#agents-and-update-rules), except alpha and the cost c, which the thesis
# does not give.
# The reading is stated explicitly (the thesis' literal one: eq. 3.1's +c on every step not
# observed, Q learning extrinsic rewards, J bootstrapping from max_a Q), so that a change of
# the package's defaults never changes this experiment's numbers (docs/readings.md).
name: cliff
description: Thesis Table 4.1 and Figures 4.2, 4.3 (cliff1, cliff2; deterministic and stochastic)
episodes: 10000
seeds: 20
root_seed: 0
max_steps: 100
gamma: 1.0
alpha: 0.1
epsilon: {start: 1.0, end: 0.0}
eval: {every: 100, episodes: 10, final_episodes: 100}
envs: [cliff1, cliff1-stochastic, cliff2, cliff2-stochastic]
agents:
  q:    {kind: q, cost: 0.01, cost_mode: skip_reward, cost_in_q: false, legacy_terminal_updates: false}
  ours: {kind: skip, k_max: 7, cost: 0.01, cost_mode: skip_reward, cost_in_q: false,
         skip_bootstrap: q, legacy_terminal_updates: false}
report:
  title: "Cliff: Table 4.1, Figures 4.2 and 4.3"
  order: 1
  thesis_table: "4.1"
  claims: [faster-than-q, fewer-decisions, fig4.3b-trajectory, fig4.3c-stochastic]
