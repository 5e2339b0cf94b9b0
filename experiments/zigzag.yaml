# Thesis Table 4.2 and Figures 4.4 and 4.5: Q-learning against the skip agent on the
# zigzag maps, deterministic and stochastic. Thesis values throughout
# (docs/design.md#agents-and-update-rules), except alpha and the cost c, which the thesis
# does not give.
# The reading is stated explicitly (the thesis' literal one: eq. 3.1's +c on every step not
# observed, Q learning extrinsic rewards, J bootstrapping from max_a Q), so that a change of
# the package's defaults never changes this experiment's numbers (docs/readings.md).
name: zigzag
description: Thesis Table 4.2 and Figures 4.4, 4.5 (zigzag1, zigzag2; deterministic and stochastic)
episodes: 10000
seeds: 20
root_seed: 0
max_steps: 100
gamma: 1.0
alpha: 0.1
epsilon: {start: 1.0, end: 0.0}
eval: {every: 100, episodes: 10, final_episodes: 100}
envs: [zigzag1, zigzag1-stochastic, zigzag2, zigzag2-stochastic]
agents:
  q:    {kind: q, cost: 0.01, cost_mode: skip_reward, cost_in_q: false, legacy_terminal_updates: false}
  ours: {kind: skip, k_max: 7, cost: 0.01, cost_mode: skip_reward, cost_in_q: false,
         skip_bootstrap: q, legacy_terminal_updates: false}
report:
  title: "ZigZag: Table 4.2, Figures 4.4 and 4.5"
  order: 2
  thesis_table: "4.2"
  claims: [faster-than-q, fewer-decisions, zero-immediately, stochastic-zigzag-fail, fig4.5-steps]
