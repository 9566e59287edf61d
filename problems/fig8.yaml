# Fig. 8 of Yu et al. (IROS 2015): sensitivity of P+S to Gaussian noise in the observations
# (contact location, additive, mm) and in the motion model (percent of each simulated step),
# for both formulations (motion as hard constraints / soft cost), mean ± std over seeds.
# Run:  tactile-nlp sweep problems/fig8.yaml --out results/fig8
# Units: mm and radians.
#
# The paper's set-up: 10000 simulated steps subsampled to T = 400 knots (square.yaml), five
# noise levels per panel, five seeds, both formulations. The noise-free case is the first
# point of both panels (solved once): (1 + 2 x 4) x 5 seeds x 2 = 90 cases.
base: square.yaml

cases:
  - {name: noise-free, set: {}}
  - {name: obs 0.5, set: {data.simulate.noise.contact_mm: 0.5}}
  - {name: obs 1, set: {data.simulate.noise.contact_mm: 1.0}}
  - {name: obs 2, set: {data.simulate.noise.contact_mm: 2.0}}
  - {name: obs 4, set: {data.simulate.noise.contact_mm: 4.0}}
  - {name: motion 5, set: {data.simulate.noise.motion_pct: 5.0}}
  - {name: motion 10, set: {data.simulate.noise.motion_pct: 10.0}}
  - {name: motion 20, set: {data.simulate.noise.motion_pct: 20.0}}
  - {name: motion 40, set: {data.simulate.noise.motion_pct: 40.0}}

matrix:
  estimation.motion: [hard, soft]
  data.simulate.seed: [0, 1, 2, 3, 4]

figures:
  - type: noise
    file: fig8.png
    panels:
      - title: "P+S, observation noise (contact location)"
        x: data.simulate.noise.contact_mm
        xlabel: "contact noise std (mm)"
        experiments: [noise-free, obs 0.5, obs 1, obs 2, obs 4]
      - title: "P+S, motion noise"
        x: data.simulate.noise.motion_pct
        xlabel: "motion noise std (% of each step)"
        experiments: [noise-free, motion 5, motion 10, motion 20, motion 40]
