# Evidence beyond four hand-drawn maps: 120 random maps from 6x6 to 12x12 (60
# deterministic, 60 with 20-50% of free cells stochastic), every map solvable within the
# horizon (checked by the DP solver when it is generated), five agents, 5 seeds each.
# gamma 0.99 so that greedy policies are not dominated by the ties and wall-bumping that
# gamma 1 allows (see the ablations); everything else as in the thesis.
name: generalization
description: Random maps (6x6 to 12x12), all agents, aggregated with IQM and stratified bootstrap
episodes: 10000
seeds: 5
root_seed: 0
max_steps: 100
gamma: 0.99
alpha: 0.1
epsilon: {start: 1.0, end: 0.0}
eval: {every: 200, episodes: 5, final_episodes: 20, trajectory_episodes: 0}
envs:
  - {random: {count: 60, sizes: [[6, 6], [12, 12]], pit_density: [0.1, 0.3], stochastic: 0.0, seed: 1}}
  - {random: {count: 60, sizes: [[6, 6], [12, 12]], pit_density: [0.1, 0.3], stochastic: [0.2, 0.5], seed: 2}}
agents:
  q:       {kind: q}
  ours:    {kind: skip, k_max: 7, cost: 0.01}
  temporl: {kind: temporl, k_max: 7}
  fixed3:  {kind: fixed, k: 3}
  amrl:    {kind: amrl, obs_cost: 0.01}
report:
  title: "Random maps"
  order: 9
  claims: [faster-than-q, fewer-decisions]
