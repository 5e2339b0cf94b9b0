# The resolved spec of generalization (overrides applied, defaults filled in);
# 'sensecost run spec.yaml' in this folder reruns exactly these runs.
name: generalization
description: Random maps (6x6 to 12x12), all agents, aggregated with IQM and stratified
  bootstrap
episodes: 10000
seeds: 5
root_seed: 0
max_steps: 100
gamma: 0.99
alpha: 0.1
epsilon:
  start: 1.0
  end: 0.0
  decay: linear
eval:
  every: 200
  episodes: 5
  final_episodes: 20
  trajectory_episodes: 0
envs:
- name: null
  id: random-9x9-p0.25-s0.00-seed2041105245
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-9x8-p0.17-s0.00-seed1314036597
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-10x9-p0.29-s0.00-seed925312022
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-9x6-p0.27-s0.00-seed293363876
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-10x8-p0.18-s0.00-seed1825957108
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-11x8-p0.17-s0.00-seed1971394106
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-11x7-p0.22-s0.00-seed1964128737
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-11x8-p0.20-s0.00-seed1324023238
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-6x9-p0.26-s0.00-seed2006600020
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-7x10-p0.29-s0.00-seed1085530459
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-7x11-p0.12-s0.00-seed394873799
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-12x6-p0.25-s0.00-seed1074204830
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-12x10-p0.30-s0.00-seed1048701035
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-7x12-p0.16-s0.00-seed1968243170
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-12x10-p0.26-s0.00-seed1649274876
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-7x12-p0.10-s0.00-seed1357903212
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-10x7-p0.21-s0.00-seed1425632876
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-11x10-p0.21-s0.00-seed684763904
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-9x6-p0.18-s0.00-seed1179570590
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-6x9-p0.12-s0.00-seed1798548660
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-8x10-p0.26-s0.00-seed479827042
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-10x11-p0.26-s0.00-seed939259889
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-6x7-p0.10-s0.00-seed1934243734
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-6x11-p0.26-s0.00-seed1572079444
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-6x8-p0.25-s0.00-seed295643866
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-9x9-p0.22-s0.00-seed982439970
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-11x7-p0.26-s0.00-seed738039022
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-11x12-p0.12-s0.00-seed931960837
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-10x10-p0.29-s0.00-seed1398337919
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-7x12-p0.12-s0.00-seed7450693
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-8x11-p0.15-s0.00-seed189340090
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-10x8-p0.29-s0.00-seed724530686
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-10x7-p0.18-s0.00-seed1365328424
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-8x11-p0.18-s0.00-seed727633893
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-8x10-p0.30-s0.00-seed1288002479
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-7x9-p0.29-s0.00-seed362546834
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-6x10-p0.24-s0.00-seed896342041
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-6x10-p0.10-s0.00-seed1304940491
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-8x8-p0.20-s0.00-seed1091938947
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-11x9-p0.29-s0.00-seed1579269064
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-10x10-p0.23-s0.00-seed613305097
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-9x8-p0.15-s0.00-seed762006472
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-10x12-p0.19-s0.00-seed2124355
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-8x8-p0.20-s0.00-seed676808752
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-11x12-p0.30-s0.00-seed810645696
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-7x9-p0.29-s0.00-seed415605737
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-6x8-p0.30-s0.00-seed934215809
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-12x6-p0.28-s0.00-seed45424924
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-9x7-p0.18-s0.00-seed110030027
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-11x8-p0.18-s0.00-seed546939325
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-12x6-p0.11-s0.00-seed1397881112
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-11x7-p0.23-s0.00-seed1941688241
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-10x9-p0.24-s0.00-seed2108828227
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-12x7-p0.10-s0.00-seed2125710543
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-12x7-p0.18-s0.00-seed2118860777
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-12x9-p0.28-s0.00-seed1186087028
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-12x12-p0.20-s0.00-seed359124865
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-7x6-p0.23-s0.00-seed2126228054
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-6x12-p0.27-s0.00-seed1460826654
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-6x6-p0.24-s0.00-seed791632589
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-11x7-p0.12-s0.29-seed888658063
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-8x12-p0.16-s0.46-seed291740220
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-9x11-p0.15-s0.46-seed1461084423
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-12x8-p0.15-s0.35-seed1303509380
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-11x9-p0.20-s0.40-seed112207276
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-11x11-p0.10-s0.41-seed1279127536
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-7x12-p0.24-s0.30-seed1617996363
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-10x6-p0.28-s0.43-seed757065744
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-9x7-p0.28-s0.22-seed33792391
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-12x9-p0.30-s0.32-seed1720735502
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-11x11-p0.21-s0.20-seed1568337177
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-9x7-p0.22-s0.26-seed401237226
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-9x11-p0.22-s0.20-seed1314813793
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-11x11-p0.25-s0.25-seed256185545
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-12x6-p0.12-s0.41-seed265561436
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-12x7-p0.25-s0.28-seed1914001237
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-6x8-p0.21-s0.42-seed1284702583
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-6x10-p0.21-s0.49-seed1285465434
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-8x6-p0.11-s0.30-seed1050159942
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-12x9-p0.14-s0.32-seed1245425671
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-8x8-p0.16-s0.50-seed693066147
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-7x10-p0.20-s0.42-seed1900216135
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-9x7-p0.28-s0.35-seed932689142
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-10x9-p0.25-s0.36-seed119322442
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-9x8-p0.14-s0.36-seed827333040
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-11x11-p0.12-s0.43-seed1446123796
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-8x8-p0.22-s0.33-seed1579722252
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-10x11-p0.29-s0.36-seed514631896
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-7x8-p0.23-s0.22-seed1521796066
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-6x7-p0.10-s0.38-seed1953023963
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-7x10-p0.18-s0.27-seed1511673650
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-6x7-p0.11-s0.29-seed1846992643
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-9x7-p0.12-s0.41-seed608972212
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-6x8-p0.10-s0.33-seed772158943
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-6x12-p0.28-s0.32-seed2018001088
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-11x8-p0.24-s0.29-seed634293771
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-6x6-p0.11-s0.27-seed1115755567
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-12x11-p0.13-s0.43-seed369844981
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-9x9-p0.21-s0.41-seed1154663808
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-10x11-p0.25-s0.47-seed1693949909
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-10x11-p0.11-s0.34-seed158663939
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-10x9-p0.24-s0.46-seed408982719
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-8x7-p0.17-s0.25-seed688659426
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-7x12-p0.23-s0.49-seed2144819480
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-6x12-p0.16-s0.32-seed929727408
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-6x10-p0.11-s0.25-seed845289144
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-6x11-p0.26-s0.37-seed1776622885
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-6x10-p0.29-s0.46-seed1038153563
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-6x10-p0.18-s0.32-seed753134407
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-10x9-p0.25-s0.28-seed344238703
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-6x6-p0.28-s0.33-seed1176095256
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-7x12-p0.30-s0.35-seed457007863
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-6x6-p0.25-s0.28-seed674978574
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-6x12-p0.14-s0.39-seed668178860
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-9x6-p0.30-s0.22-seed1739781988
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-9x10-p0.27-s0.50-seed130071254
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-6x7-p0.23-s0.39-seed687018941
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-9x12-p0.19-s0.49-seed1437176220
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-11x10-p0.24-s0.39-seed1352372285
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
- name: null
  id: random-6x11-p0.10-s0.42-seed920921614
  map: null
  slip: null
  slip_to: null
  max_steps: null
  gym_kwargs: {}
agents:
  q:
    kind: q
    cost: 0.01
    cost_mode: observation_cost
    cost_in_q: false
    intermediate_updates: true
    tie_break: random
    precision: float64
    legacy_terminal_updates: false
    gamma: null
    alpha: null
    epsilon: null
  ours:
    kind: skip
    k_max: 7
    cost: 0.01
    cost_mode: observation_cost
    cost_in_q: true
    skip_bootstrap: j_greedy
    intermediate_updates: true
    skip_updates: chosen
    tie_break: random
    k_ties: random
    precision: float64
    legacy_terminal_updates: false
    gamma: null
    alpha: null
    epsilon: null
  temporl:
    kind: temporl
    k_max: 7
    tie_break: random
    k_ties: random
    precision: float64
    legacy_terminal_updates: false
    gamma: null
    alpha: null
    epsilon: null
  fixed3:
    kind: fixed
    k: 3
    cost: 0.01
    cost_mode: observation_cost
    cost_in_q: true
    intermediate_updates: true
    tie_break: random
    precision: float64
    legacy_terminal_updates: false
    gamma: null
    alpha: null
    epsilon: null
  amrl:
    kind: amrl
    tie_break: random
    obs_cost: 0.01
    gamma: null
    alpha: null
    epsilon: null
sweep: null
variants: null
report:
  title: Random maps
  order: 9
  thesis_table: null
  claims:
  - faster-than-q
  - fewer-decisions
  baseline: q
  method: ours
  envs: null
  rank: null
  obs_costs: null
