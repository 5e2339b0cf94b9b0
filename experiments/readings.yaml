# Which algorithm did the thesis run? Its method chapter gives no update equations, so the
# sensing cost has several readings, each a setting of the agents' options:
#   cost_mode: skip_reward (eq. 3.1: +c on every step not observed) or observation_cost
#     (chapter 1: -c on every observed step, once per decision);
#   cost_in_q: whether the behaviour table Q learns the total reward of eq. 3.2 too, for
#     the Q-learning baseline ("vanilla Q-learning", or "k = 1" of the same agent) and for
#     ours separately;
#   skip_bootstrap (ours): what the skip table's target bootstraps from: max_a Q(s'),
#     the composite greedy policy's J value, or max_{a,k} J(s', a, k).
# They are crossed jointly with the factors the ablations showed to matter: the learning
# rate (0.1, or TempoRL's code's 0.5), TempoRL's code's updates at episode ends, and the
# discount (the thesis' 1, or 0.99). 192 settings x 8 maps x 2 agents (120 distinct agent
# settings: Q's runs do not depend on ours' options): a screen at 5 seeds;
# the best settings are rerun at 20 seeds by `sensecost reproduce` (docs/readings.md).
name: readings
description: The readings of the sensing cost crossed with alpha, legacy terminal updates and gamma
episodes: 10000
seeds: 5
root_seed: 0
max_steps: 100
gamma: 1.0
alpha: 0.1
epsilon: {start: 1.0, end: 0.0}
eval: {every: 100, episodes: 10, final_episodes: 100}
envs: [cliff1, cliff1-stochastic, cliff2, cliff2-stochastic,
       zigzag1, zigzag1-stochastic, zigzag2, zigzag2-stochastic]
agents:
  q:    {kind: q, cost: 0.01}
  ours: {kind: skip, k_max: 7, cost: 0.01}
sweep:
  agents.*.cost_mode: [skip_reward, observation_cost]
  agents.q.cost_in_q: [false, true]
  agents.ours.cost_in_q: [false, true]
  agents.ours.skip_bootstrap: [q, j_greedy, j_max]
  alpha: [0.1, 0.5]
  agents.*.legacy_terminal_updates: [false, true]
  gamma: [1.0, 0.99]
report:
  title: "Which reading did the thesis run? The readings of the sensing cost, ranked"
  order: 5
  thesis_table: ["4.1", "4.2"]
  claims: [zero-immediately, stochastic-zigzag-fail, fig4.3b-trajectory, fig4.3c-stochastic,
           fig4.5-steps]
  rank:
    top: 3
    confirm: [cliff, zigzag, cliff2_cost, cliff2_kmax]
    explain: [zigzag2/ours/success, zigzag2/q/success, cliff1/q/success,
              cliff1-stochastic/ours/success]
