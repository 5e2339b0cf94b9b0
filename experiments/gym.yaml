# Gymnasium's toy-text envs through their P tables, on the same runner: FrozenLake 4x4
# and 8x8 (slippery), CliffWalking and Taxi. gamma 0.99, as these envs are usually run.
name: gym
description: Gymnasium toy-text envs (FrozenLake 4x4 and 8x8, CliffWalking, Taxi)
episodes: 10000
seeds: 10
root_seed: 0
max_steps: 100
gamma: 0.99
alpha: 0.1
epsilon: {start: 1.0, end: 0.0}
eval: {every: 100, episodes: 10, final_episodes: 100}
envs:
  - {id: FrozenLake-v1, name: frozenlake4x4}
  - {id: FrozenLake-v1, name: frozenlake8x8, gym_kwargs: {map_name: 8x8}, max_steps: 200}
  - {id: CliffWalking-v1, name: cliffwalking}
  - {id: Taxi-v4, name: taxi, max_steps: 200}
agents:
  q:       {kind: q}
  ours:    {kind: skip, k_max: 7, cost: 0.01}
  temporl: {kind: temporl, k_max: 7}
  amrl:    {kind: amrl, obs_cost: 0.01}
report:
  title: "Gymnasium's toy-text envs"
  order: 8
  claims: [faster-than-q, fewer-decisions]
