# The neighbouring methods on the thesis' eight maps, on the same footing: Q-learning,
# ours (the thesis' skip agent), TempoRL, static frame skipping at k = 2, 4 and 7, and
# Active-Measure RL. Thesis settings (variant "thesis") and the same with gamma 0.99.
name: agents
description: All agents on the thesis maps (decisions, observations, costed return, speed)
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
agents:
  q:       {kind: q}
  ours:    {kind: skip, k_max: 7, cost: 0.01}
  temporl: {kind: temporl, k_max: 7}
  fixed2:  {kind: fixed, k: 2}
  fixed4:  {kind: fixed, k: 4}
  fixed7:  {kind: fixed, k: 7}
  amrl:    {kind: amrl, obs_cost: 0.01}
variants:
  thesis: {}
  gamma0.99: {gamma: 0.99}
report:
  title: "All agents on the thesis' maps"
  order: 6
  claims: [faster-than-q, fewer-decisions]
