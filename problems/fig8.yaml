# Fig. 8 of Yu et al. (IROS 2015): sensitivity of P+S to Gaussian noise in the observations
# (contact location, additive, mm) and in the motion model (percent of each simulated step),
# for both formulations (motion as hard constraints / soft cost), mean ± std over seeds.
# Run:  tactile-nlp sweep problems/fig8.yaml --out results/fig8
# Units: mm and radians.
#
# REDUCED to fit the time budget on 2 cores: the full version (10000 steps, T = 400, 5 seeds
# = 100 cases) was estimated at > 40 min because soft-mode solves take 30-100 s each at
# T = 400. Here: data.simulate.steps 5000 with estimation.subsample 25 (T = 200 knots, half
# the paper's push), 3 seeds, 5 noise levels per panel, both formulations = 60 cases.
base: square.yaml

cases:
  - {name: obs 0, set: {data.simulate.noise.contact_mm: 0.0}}
  - {name: obs 0.5, set: {data.simulate.noise.contact_mm: 0.5}}
  - {name: obs 1, set: {data.simulate.noise.contact_mm: 1.0}}
  - {name: obs 2, set: {data.simulate.noise.contact_mm: 2.0}}
  - {name: obs 4, set: {data.simulate.noise.contact_mm: 4.0}}
  - {name: motion 0, set: {data.simulate.noise.motion_pct: 0.0}}
  - {name: motion 5, set: {data.simulate.noise.motion_pct: 5.0}}
  - {name: motion 10, set: {data.simulate.noise.motion_pct: 10.0}}
  - {name: motion 20, set: {data.simulate.noise.motion_pct: 20.0}}
  - {name: motion 40, set: {data.simulate.noise.motion_pct: 40.0}}

matrix:
  data.simulate.steps: [5000]
  estimation.subsample: [25]
  estimation.motion: [hard, soft]
  data.simulate.seed: [0, 1, 2]

figures:
  - type: noise
    file: fig8.png
    panels:
      - title: "P+S, observation noise (contact location)"
        x: data.simulate.noise.contact_mm
        xlabel: "contact noise std (mm)"
        experiments: [obs 0, obs 0.5, obs 1, obs 2, obs 4]
      - title: "P+S, motion noise"
        x: data.simulate.noise.motion_pct
        xlabel: "motion noise std (% of each step)"
        experiments: [motion 0, motion 5, motion 10, motion 20, motion 40]
