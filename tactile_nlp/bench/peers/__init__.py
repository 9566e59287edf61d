"""Peer solvers: other optimisers on the same problem as IPOPT, for the benchmarks.

A peer takes what the pipeline takes (the problem, the contact log, the truth, and
optionally a start: an estimate whose shape and poses it starts from instead of the
problem's initial guess) and returns a :class:`PeerResult`: per solve stage, wall times,
evaluation counts, the time spent inside the problem's callbacks (and, of that, inside the
CasADi evaluations of the model), G, the final cost and G after every iteration (the
trace, from which the benchmark reads the time to reach a given G). Peers reuse the
pipeline's NLP (residuals, structured Jacobians, start, fixed variables), so that a
comparison with IPOPT differs in the optimiser only. Peers take least squares only: they
solve the soft-penalty cost (``estimation.motion: soft``), with the two centroid gauge
constraints as residuals weighted by sqrt(centroid_weight).

The peers: ``trf`` (scipy ``least_squares``, trust-region-reflective: the paper's MATLAB
``lsqnonlin``), ``gtsam`` (Levenberg-Marquardt on a GTSAM factor graph) and ``ceres``
(Levenberg-Marquardt in Ceres through pyceres) and ``symforce`` (SymForce's C++
Levenberg-Marquardt); the last three are optional extras (``pip install -e ".[peers]"``)
and share the factor view of the residuals in :mod:`tactile_nlp.bench.peers.factors`.
"""
