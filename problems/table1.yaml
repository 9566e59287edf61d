# Table I of Yu et al., "Shape and pose recovery from planar pushing" (IROS 2015), each
# experiment solved with the motion model as hard constraints and as a soft cost.
# Run:  tactile-nlp sweep problems/table1.yaml --out results/table1
# Units: mm and radians.
#
# Experiments (paper Section V):
#   P+S    estimate poses and shape            P   poses only (true shape given)
#   S      shape only (true poses given)       P+S-x  P+S with the weight of term x set to 0
# Choice for the ablations in hard mode: the motion terms are constraints there, and a zero
# weight removes the constraint (formulation.Structure.hard_linear = K > 0, hard_angular =
# L > 0). So hard "P+S-K" drops the linear motion-cone / limit-surface constraint and hard
# "P+S-L" the angular one; in soft mode a zero weight simply drops the cost term.
# "P+S r30" rows use the paper's 30 mm initial circle instead of our data-derived "auto"
# radius (estimation.initial_guess.radius_mm).
base: square.yaml

cases:
  - {name: P+S, set: {}}
  - {name: P, set: {estimation.mode: P}}
  - {name: S, set: {estimation.mode: S}}
  - {name: P+S-D, set: {estimation.weights.D: 0}}
  - {name: P+S-G, set: {estimation.weights.G: 0}}
  - {name: P+S-K, set: {estimation.weights.K: 0}}
  - {name: P+S-L, set: {estimation.weights.L: 0}}
  - {name: P+S-S, set: {estimation.weights.S: 0}}
  - {name: P+S r30, set: {estimation.initial_guess.radius_mm: 30}}

matrix:
  estimation.motion: [hard, soft]

# Paper Table I: G (mm), final cost ("Resnorm"), time (s; the paper lists 10^3 s).
paper:
  P+S: {G_mm: 7.1, resnorm: 6.5, time_s: 1900}
  P: {G_mm: 5.3, resnorm: 0.0, time_s: 2500}
  S: {G_mm: 4.6, resnorm: 1.6, time_s: 2400}
  P+S-D: {G_mm: 7.6, resnorm: 0.0, time_s: 2500}
  P+S-G: {G_mm: 9.0, resnorm: 17.1, time_s: 2400}
  P+S-K: {G_mm: 9.8, resnorm: 20.5, time_s: 2300}
  P+S-L: {G_mm: 6.5, resnorm: 0.0, time_s: 2100}
  P+S-S: {G_mm: 7.5, resnorm: 0.0, time_s: 2500}
  P+S r30: {G_mm: 7.1, resnorm: 6.5, time_s: 1900}

figures:
  - {type: bars, file: table1_G.png, value: G_mm, ylabel: "G (mm)"}
