# Thesis Figure 4.6a: the intrinsic reward c on cliff2. The thesis does not give its
# values. c = 0 is the no-cost control; 0.001 to 0.01 are small against the +-1 task
# rewards (a 7-step skip earns at most 0.06); 0.05 and 0.1 are large enough that a skip's
# intrinsic reward (up to 0.3 and 0.6) competes with the task reward itself, which is
# where an effect on behaviour, not just speed, should appear.
# The reading is stated explicitly (the thesis' literal one: eq. 3.1's +c on every step not
# observed, Q learning extrinsic rewards, J bootstrapping from max_a Q), so that a change of
# the package's defaults never changes this experiment's numbers (docs/readings.md).
name: cliff2_cost
description: Thesis Figure 4.6a (intrinsic reward c on cliff2)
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
  q:    {kind: q, cost: 0.01, cost_mode: skip_reward, cost_in_q: false, legacy_terminal_updates: false}
  ours: {kind: skip, k_max: 7, cost: 0.01, cost_mode: skip_reward, cost_in_q: false,
         skip_bootstrap: q, legacy_terminal_updates: false}
sweep:
  agents.ours.cost: [0, 0.001, 0.01, 0.05, 0.1]
report:
  title: "Figure 4.6a: the intrinsic reward c"
  order: 3
  claims: [cost-speed-not-final]
