# TempoRL's tabular setting (Biedenkapp et al., ICML 2021) as its public code runs it
# (automl/TabularTempoRL): its three maps in their original orientation, alpha 0.5,
# gamma 0.99, k_max 7, 10,000 episodes, one greedy evaluation episode after every
# training episode, its three exploration schedules, and 100 seeds (its experiments/
# folder holds 100 seeds of every map and schedule, and Figure 5a says 100).
# Agents: vanilla Q-learning (a plain kind q learns no sensing cost, as TempoRL's Q);
# temporl, TempoRL as its code runs it: at greedy evaluation ties between skip lengths go
# to the largest (k_ties: largest), and the rest of a macro-step that ended the episode
# is still learned from (legacy_terminal_updates); temporl-rule, TempoRL's update rule
# alone (the kind at its defaults), so that the report shows what the code's two
# behaviours change. results/README.md shows TempoRL's published numbers beside ours
# (sensecost/data/temporl_values.csv); docs/design.md discusses the differences.
name: temporl
description: TempoRL's tabular setting and metrics (normalised AUC, decisions, speed-up)
episodes: 10000
seeds: 100
root_seed: 0
max_steps: 100
gamma: 0.99
alpha: 0.5
epsilon: {start: 1.0, end: 0.0, decay: linear}
eval: {every: 1, episodes: 1, final_episodes: 100, trajectory_episodes: 10}
envs: [temporl-cliff, temporl-bridge, temporl-zigzag]
agents:
  q:       {kind: q}
  temporl: {kind: temporl, k_max: 7, k_ties: largest, legacy_terminal_updates: true}
  temporl-rule: {kind: temporl, k_max: 7}
variants:
  linear: {}
  log: {epsilon: {start: 1.0, end: 0.0, decay: log}}
  const: {epsilon: {start: 0.1, end: 0.1, decay: const}}
report:
  title: "TempoRL's setting"
  order: 7
