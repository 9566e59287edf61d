"""The registry of residual terms: declarations, settings and docs that follow it, each
term's structured derivatives against CasADi AD, and terms added from outside the
registry (the extension points the design promises)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from tactile_nlp.config.estimation_settings import WeightsSpec
from tactile_nlp.estimate.initial_guess import resample_polygon
from tactile_nlp.model.mechanics import limit_surface_c
from tactile_nlp.nlp.formulation import build, parameter_values, prepare_data
from tactile_nlp.nlp.free_space import probe_samples
from tactile_nlp.nlp.functions import convexity_function, free_space_function, observation_function
from tactile_nlp.nlp.layout import ParamField, Structure, global_scalar
from tactile_nlp.nlp.terms import (
    FIRST_POSE,
    GLOBAL,
    NEXT_POSE,
    POSE,
    SHAPE,
    TERMS,
    WEIGHT_KEYS,
    WEIGHTS,
    GlobalInput,
    PoseInput,
    Scope,
    ShapeInput,
    Term,
    Weight,
    hard_constraint_flags,
    parameter_fields,
    term,
    terms_table,
)

ROOT = Path(__file__).resolve().parents[2]
WEIGHTS_DICT = {w.key: w.default for w in WEIGHTS}


ALL_OPTIONAL = tuple(t.name for t in TERMS if t.optional)


def _structure(data, **kw) -> Structure:
    return Structure(8, data.n_knots, data.steps.shape[1], optional_terms=ALL_OPTIONAL, **kw)


@pytest.fixture(scope="module")
def short_log(square, square_log):
    """The square's 1,200-step log, its c (mm) and the square resampled to 8 points."""
    log, info = square_log(1200)
    return log, info.c, resample_polygon(square, 8)


def _point(nlp, log, data, c, shape8, seed=1, values=None):
    """A perturbed truth x and p with the values the layout's fields need."""
    lay = nlp.layout
    vals = {**parameter_values(0.3, 0.25), **(values or {})}
    weights = {t.weight.key: t.weight.default for t in nlp.terms if t.weight is not None}
    p = lay.pack_p(data, weights, **{k: v for k, v in vals.items() if k in lay.p_fields})
    glob = {"c": c, "mu": 0.25, "probe_offset": 0.2}
    x = lay.pack_x(shape8, log.true_pose[data.knots], **{n: glob[n] for n in lay.globals})
    dx = np.random.default_rng(seed).normal(0, 0.3, x.shape)
    for n in lay.globals:  # small moves of the globals (mu stays inside a sane range)
        dx[lay.global_index(n)] *= {"c": 1.0, "mu": 0.1, "probe_offset": 1.0}[n]
    return x + dx, p


# --- declarations --------------------------------------------------------------------


def test_registry_declarations_match_the_functions():
    s = Structure(8, 12, 25)
    names = [t.name for t in TERMS]
    assert len(set(names)) == len(names)
    for t in TERMS:
        f = t.function(s)
        assert f.n_in() == len(t.inputs), t.name
        assert f.numel_out(t.output) == t.rows_for(s), t.name
        for inp, i in zip(t.inputs, range(f.n_in())):
            if isinstance(inp, ParamField):
                rows, cols = inp.entry_shape(s)
                assert f.numel_in(i) == rows * cols, (t.name, inp.name)
                assert inp.per in (None, t.scope.per), (t.name, inp.name)
            elif isinstance(inp, PoseInput):
                assert f.numel_in(i) == 3, (t.name, inp.name)
            elif isinstance(inp, ShapeInput):
                assert f.size_in(i) == (8, 2)
            else:
                assert isinstance(inp, GlobalInput) and f.numel_in(i) == 1
                global_scalar(inp.name)  # declared in layout.GLOBALS
        assert (t.weight is None) == t.constraint, t.name  # costs are weighted here
        if t.hard is not None:
            assert hasattr(s, t.hard), t.name  # the Structure flag exists


def test_registry_weights_agree_with_weights_spec():
    """The YAML keys of estimation.weights (WeightsSpec, made from the registry) are the
    registry's weight keys, in the same order, with the same defaults and docs; the paper's
    weights are the defaults."""
    paper = {"D": 10.0, "G": 0.5, "K": 1.0, "L": 10.0, "S": 1.0}
    assert {k: WEIGHTS_DICT[k] for k in paper} == paper
    # the priors of estimated physics (1 / sd^2: sd 0.2 of c's relative deviation, 0.1 of
    # mu_c, 1 mm of the probe offset), the gap prior's hinge (mm^-2), free space, convexity
    # and the size prior of partial logs
    assert {k: v for k, v in WEIGHTS_DICT.items() if k not in paper} == {
        "F": 10.0, "V": 0.0, "R": 1.0,
        "c_prior": 25.0, "mu_prior": 100.0, "offset_prior": 1.0, "gap": 1.0,
        # contacts from the probe: the force inside the friction cone (rad^-2)
        "cone": 100.0}
    fields = dataclasses.fields(WeightsSpec)
    assert tuple(f.name for f in fields) == WEIGHT_KEYS
    assert {f.name: f.default for f in fields} == WEIGHTS_DICT
    assert {f.name: f.metadata["setting"].doc for f in fields} == {w.key: w.doc for w in WEIGHTS}


def test_the_method_page_holds_the_current_terms_table():
    text = (ROOT / "docs" / "method.md").read_text()
    dedented = "\n".join(line[2:] if line.startswith("  |") else line
                         for line in text.splitlines())
    assert terms_table() in dedented, "docs/method.md: paste `python -m tactile_nlp.nlp.terms`"


def test_hard_flags_follow_positive_weights():
    assert hard_constraint_flags(WEIGHTS_DICT) == {"hard_linear": True, "hard_angular": True}
    assert hard_constraint_flags({**WEIGHTS_DICT, "K": 0.0}) == {
        "hard_linear": False, "hard_angular": True}


def test_roles_in_hard_and_soft_motion():
    hard, soft = Structure(8, 5, 1, motion="hard", hard_angular=False), Structure(8, 5, 1,
                                                                                    motion="soft")
    assert {t.name: t.role(hard) for t in TERMS} == {
        "D": "cost", "G": "cost", "K": "constraint", "L": None, "S": "cost", "F": None,
        "V": None, "R": None, "centroid": "constraint", "limit_surface": None, "c_prior": None,
        "mu_prior": None, "offset_prior": None, "gap": "cost", "D_probe": None, "cone": None,
        "K_probe": None, "L_probe": None}
    assert {t.name: t.role(soft) for t in TERMS}["L"] == "cost"
    # contacts from the probe: D, G, K, L give way to their forms with the symbolic contact
    probe = Structure(8, 5, 1, motion="hard", hard_angular=False, probe_contacts=True)
    assert {n: term(n).role(probe) for n in ("D", "G", "K", "L", "D_probe", "cone",
                                             "K_probe", "L_probe")} == {
        "D": None, "G": None, "K": None, "L": None, "D_probe": "cost", "cone": "cost",
        "K_probe": "constraint", "L_probe": None}
    listed = Structure(8, 5, 1, optional_terms=("F",))
    assert {t.name: t.role(listed) for t in TERMS if t.optional} == {
        "F": "cost", "V": None, "R": None}
    free = Structure(8, 5, 1, limit_surface="free", friction="free", probe_offset="free")
    assert {n: term(n).role(free) for n in ("limit_surface", "c_prior", "mu_prior",
                                            "offset_prior")} == {
        "limit_surface": None, "c_prior": "cost", "mu_prior": "cost", "offset_prior": "cost"}
    assert term("limit_surface").role(Structure(8, 5, 1, lift_c=True)) == "constraint"


def test_parameter_fields_are_unique_and_ordered_shared_first():
    fields = parameter_fields()
    names = [f.name for f in fields]
    assert names[0] == "weights" and len(set(names)) == len(names)
    assert {"tau", "robust_scale", "mu", "obs", "steps"} <= set(names)
    per = [f.per for f in fields]
    assert per == sorted(per, key=lambda v: {None: 0, "knot": 1, "interval": 2}[v])


# --- every term alone: structured derivatives = AD -----------------------------------


def _variants(t: Term) -> list[dict]:
    out = [{"motion": "soft"}, {"motion": "soft", "threads": 2}]
    if t.hard is not None:
        out.append({"motion": "hard"})
    names = {i.name for i in t.inputs if isinstance(i, GlobalInput)}
    if "c" in names:
        out += [{"motion": "soft", "limit_surface": "free"},
                {"motion": "hard", "limit_surface": "free"},
                {"motion": "soft", "lift_c": True},  # c a variable tied to c(shape)
                {"motion": "hard", "lift_c": True}]
    if "mu" in names:
        out += [{"motion": "soft", "friction": "free"},
                {"motion": "hard", "friction": "free", "limit_surface": "free"}]
    if "probe_offset" in names:
        out += [{"motion": "soft", "probe_offset": "free"},
                {"motion": "hard", "probe_offset": "free", "friction": "free"}]
    if t.active is not None:  # the structures where the term is part of the NLP
        out = [kw for kw in out if t.active(Structure(8, 5, 1, probe_contacts=True, **kw))] or [
            {"motion": "soft", "limit_surface": "free", "friction": "free",
             "probe_offset": "free"}] + ([{"motion": "soft"}] if t.active(Structure(8, 5, 1))
                                         else [])
    if t.robust:
        out += [{"motion": "soft", "robust": "huber"}, {"motion": "soft", "robust": "soft_l1"}]
    if t.scope.per == "interval":
        out.append({"motion": "soft", "motion_intervals": (0, 1, 2, 4, 5, 7),
                    "cut_intervals": (3, 6)})
    if t.active is not None and t.active(Structure(8, 5, 1, probe_contacts=True)) and not \
            t.active(Structure(8, 5, 1)):  # contacts from the probe: every variant has them
        out = [{**kw, "probe_contacts": True} for kw in out]
    if t.scope.name == "cut":  # items only where intervals are cut
        out = [{**kw, "motion_intervals": (0, 1, 2, 4, 5, 7), "cut_intervals": (3, 6)}
               for kw in out]
    return out


def _data_with_free_space(log, clearance=5.5):
    """The short log's data with the free-space samples (some of them active: the perturbed
    poses of ``_point`` push the probe into the polygon here and there)."""
    data = prepare_data(log, 25)
    return dataclasses.replace(data, free_space=probe_samples(
        log.probe, log.normal, data.knots, 25, data.motion_intervals, clearance))


@pytest.mark.parametrize("t", TERMS, ids=lambda t: t.name)
def test_each_term_alone_has_structured_derivatives_equal_to_ad(short_log, check_derivatives, t):
    log, c, shape8 = short_log
    data = _data_with_free_space(log)
    for kw in _variants(t):
        s = _structure(data, **kw)
        nlp = build(s, terms=(t,))
        role = t.role(s)
        blocks = nlp.residual_blocks if role == "cost" else nlp.constraint_blocks
        n_items = len(t.scope.items(s))
        assert blocks == {t.name: slice(0, t.rows_for(s) * n_items)}, kw
        x, p = _point(nlp, log, data, c, shape8)
        check_derivatives(nlp, x, p)


@pytest.mark.parametrize("t", [t for t in TERMS if t.robust], ids=lambda t: t.name)
def test_robust_terms_take_the_robust_loss(short_log, t):
    """A term declared robust gets rows whose square is 2 rho(r): Huber, scale 0.1."""
    log, c, shape8 = short_log
    data = prepare_data(log, 25)
    rows = {}
    for kind in ("none", "huber"):
        probe = {"probe_contacts": True} if t.name.endswith("_probe") else {}
        nlp = build(_structure(data, motion="soft", robust=kind, **probe), terms=(t,))
        x, p = _point(nlp, log, data, c, shape8, seed=3, values={"robust_scale": 0.1})
        x[nlp.layout.pose_slice] += 2.0  # far off
        rows[kind] = np.asarray(nlp.residual_function()(x, p)).ravel()
    sw, scale = np.sqrt(t.weight.default), 0.1
    a = np.abs(rows["none"]) / sw / scale
    big, small = a > 1, a <= 1
    assert big.sum() > 10 and small.any()
    np.testing.assert_allclose(np.abs(rows["huber"][big]), sw * scale * np.sqrt(2 * a[big] - 1),
                               rtol=1e-9)
    np.testing.assert_allclose(rows["huber"][small], rows["none"][small], rtol=1e-12)


# --- terms from outside the registry: the extension points ---------------------------

C_PRIOR = ParamField("c_prior", "prior mean of c (mm)")


def _prior_c_function(s: Structure) -> ca.Function:
    c, c0 = ca.SX.sym("c"), ca.SX.sym("c0")
    return ca.Function("prior_c", [c, c0], [c - c0])


PRIOR_C = Term("prior_c", "weak prior on c", GLOBAL, 1, (GlobalInput("c"), C_PRIOR),
               _prior_c_function, weight=Weight("prior_c", 0.01, "prior on c"))


def _arrival_function(s: Structure) -> ca.Function:
    n = 2 * s.n_points + 3
    shape, q0 = ca.SX.sym("shape", s.n_points, 2), ca.SX.sym("q0", 3)
    lm, zbar = ca.SX.sym("L", n, n), ca.SX.sym("zbar", n)
    return ca.Function("arrival", [shape, q0, lm, zbar],
                       [ca.mtimes(lm, ca.vertcat(ca.vec(shape), q0) - zbar)])


ARRIVAL = Term(
    "arrival", "Gaussian prior on the shape and the first pose: L (z - z_bar)", GLOBAL,
    "2*N + 3", (SHAPE, FIRST_POSE,
                ParamField("arrival_L", "square root information", shape=lambda s: (
                    2 * s.n_points + 3, 2 * s.n_points + 3)),
                ParamField("arrival_zbar", "prior mean", shape=lambda s: (2 * s.n_points + 3, 1))),
    _arrival_function)  # unweighted cost


def _still_function(s: Structure) -> ca.Function:
    q, q1 = ca.SX.sym("q", 3), ca.SX.sym("q_next", 3)
    return ca.Function("still", [q, q1], [q1 - q])


GAPS = Scope("gap", "interval",
             lambda s: sorted(set(range(s.n_knots - 1)) - set(s.intervals())),
             "intervals across a contact gap")
STILL = Term("still", "held still across a contact gap", GAPS, 3, (POSE, NEXT_POSE),
             _still_function, weight=Weight("still", 1.0, "held still"))


@pytest.mark.parametrize("limit_surface", ["shape", "free"])
def test_a_new_prior_on_c_is_one_term(short_log, check_derivatives, limit_surface):
    """A global-scope term on c: through the shape (chain rule) or on the free variable."""
    log, c, shape8 = short_log
    data = prepare_data(log, 25)
    s = _structure(data, motion="soft", limit_surface=limit_surface)
    nlp = build(s, terms=TERMS + (PRIOR_C,))
    assert "c_prior" in nlp.layout.p_fields and nlp.layout.weight_keys[-1] == "prior_c"
    lay = nlp.layout
    x = _point(nlp, log, data, c, shape8, values={"c_prior": 30.0})[0]
    p = lay.pack_p(data, {**WEIGHTS_DICT, "prior_c": 0.04}, c_prior=30.0,
                   **parameter_values(0.3, 0.25))
    r = np.asarray(nlp.residual_function()(x, p)).ravel()[nlp.residual_blocks["prior_c"]]
    shape, _, c_free = lay.unpack_x(x)
    c_now = c_free if limit_surface == "free" else limit_surface_c(shape)
    assert r[0] == pytest.approx(0.2 * (c_now - 30.0), rel=1e-12)
    check_derivatives(nlp, x, p)


def test_a_new_arrival_cost_is_one_term(short_log, check_derivatives):
    log, c, shape8 = short_log
    data = prepare_data(log, 25)
    nlp = build(_structure(data, motion="hard"), terms=TERMS + (ARRIVAL,))
    n = 2 * 8 + 3
    rng = np.random.default_rng(5)
    lm, zbar = rng.normal(size=(n, n)), rng.normal(size=n)
    x = _point(nlp, log, data, c, shape8, values={"arrival_L": lm, "arrival_zbar": zbar})[0]
    p = nlp.layout.pack_p(data, WEIGHTS_DICT, arrival_L=lm.T.ravel(), arrival_zbar=zbar,
                          **parameter_values(0.3, 0.25))
    r = np.asarray(nlp.residual_function()(x, p)).ravel()[nlp.residual_blocks["arrival"]]
    z = np.r_[x[nlp.layout.shape_slice], x[nlp.layout.pose_slice][:3]]
    np.testing.assert_allclose(r, lm @ (z - zbar), rtol=1e-10, atol=1e-10)
    check_derivatives(nlp, x, p)


def test_a_new_held_still_term_on_gap_intervals_is_one_term(short_log, check_derivatives):
    log, c, shape8 = short_log
    data = prepare_data(log, 25)
    s = _structure(data, motion="soft", motion_intervals=(0, 1, 2, 4, 5, 7))
    nlp = build(s, terms=TERMS + (STILL,))
    gaps = GAPS.items(s)
    last = max(b.stop for k, b in nlp.residual_blocks.items() if k != "still")  # appended
    assert nlp.residual_blocks["still"] == slice(last, last + 3 * len(gaps))
    x, p = _point(nlp, log, data, c, shape8)
    r = np.asarray(nlp.residual_function()(x, p)).ravel()[nlp.residual_blocks["still"]]
    poses = nlp.layout.unpack_x(x)[1]
    expected = np.concatenate([poses[j + 1] - poses[j] for j in gaps])
    np.testing.assert_allclose(r, expected, rtol=1e-12, atol=1e-12)
    check_derivatives(nlp, x, p)


def test_pose_inputs_out_of_knot_order_are_refused(short_log):
    log, _, _ = short_log
    data = prepare_data(log, 25)
    backwards = dataclasses.replace(STILL, name="backwards", scope=term("K").scope,
                                    inputs=(NEXT_POSE, POSE))
    with pytest.raises(ValueError, match="increasing knot order"):
        build(_structure(data, motion="soft"), terms=(backwards,))


def test_declared_rows_are_checked(short_log):
    log, _, _ = short_log
    data = prepare_data(log, 25)
    wrong = dataclasses.replace(STILL, name="wrong", rows=2, scope=term("K").scope)
    with pytest.raises(ValueError, match="declares 2 rows"):
        build(_structure(data, motion="soft"), terms=(wrong,))


# --- the terms of the time line and of unknown physics, on hand-computed cases -------


def test_gap_prior_is_zero_within_the_probe_travel_and_a_hinge_beyond():
    from tactile_nlp.nlp.functions import gap_function

    f = gap_function()
    q0 = np.array([1.0, 2.0, 0.1])
    moved = q0 + [3.0, 4.0, 0.2]  # 5 mm and 0.2 rad; c = 40 mm: c |dtheta| = 8 mm
    r = np.asarray(f(q0, moved, 40.0, 6.0)).ravel()
    assert r == pytest.approx([0.0, 2.0], abs=1e-5)
    r = np.asarray(f(q0, moved, 40.0, 4.0)).ravel()
    assert r == pytest.approx([1.0, 4.0], abs=1e-5)
    assert np.all(np.asarray(f(q0, q0, 40.0, 0.0)) == pytest.approx(0.0, abs=1e-4))


def test_limit_surface_term_is_c_minus_scaled_c_of_the_shape(square):
    from tactile_nlp.nlp.functions import limit_surface_function

    c_sq = float(limit_surface_c(square))
    out = limit_surface_function(4)(40.0, square, 1.1)
    assert float(out[0]) == pytest.approx(40.0 - 1.1 * c_sq, rel=1e-12)  # constraint, mm
    assert float(out[1]) == pytest.approx(40.0 / (1.1 * c_sq) - 1, rel=1e-12)  # prior


def test_an_estimated_mu_changes_the_sliding_prediction(short_log):
    """mu_c enters the motion chain (the motion cone's edges): a different mu predicts a
    different pose, and its Jacobian column equals finite differences."""
    from tactile_nlp.nlp.functions import prediction_function, prediction_jacobian

    log, c, _ = short_log
    data = prepare_data(log, 25)
    q, steps = log.true_pose[0], data.steps[0].ravel()
    f, jf = prediction_function(25), prediction_jacobian(25, (0, 1, 2))
    p1 = np.asarray(f(q, c, 0.25, 0.0, steps)).ravel()
    p2 = np.asarray(f(q, c, 0.45, 0.0, steps)).ravel()
    assert np.abs(p1 - p2).max() > 1e-3
    _, jac = jf(q, c, 0.25, 0.3, steps)
    jac = np.asarray(jac)
    h = 1e-6
    for col, (dmu, doff) in ((4, (h, 0)), (5, (0, h))):
        fd = (np.asarray(f(q, c, 0.25 + dmu, 0.3 + doff, steps)).ravel()
              - np.asarray(f(q, c, 0.25 - dmu, 0.3 - doff, steps)).ravel()) / (2 * h)
        np.testing.assert_allclose(jac[:, col], fd, rtol=1e-5, atol=1e-8)


def test_the_probe_offset_moves_the_contact_along_the_normal(square):
    """contacts = probe - (r + delta) n: the observed contact 2 mm outside the bottom edge
    lies on it with delta = 2 mm."""
    f = observation_function(4, "weighted")
    z = np.array([10.0, -52.0, 0.0, -1.0])
    d0 = float(f([0, 0, 0], square, z, 0.3, 1.0, 0.0)[0])
    d2 = float(f([0, 0, 0], square, z, 0.3, 1.0, 2.0)[0])
    assert d0 == pytest.approx(2.0, abs=1e-6) and d2 == pytest.approx(0.0, abs=1e-6)


def test_priors_are_the_deviation_from_the_belief():
    from tactile_nlp.nlp.functions import deviation_function

    assert float(deviation_function("mu_prior")(0.31, 0.25)) == pytest.approx(0.06)
# --- the free-space and convexity terms on hand-computed cases -------------------------


def test_free_space_rows_by_hand(square):
    """Probe samples against the square, each row w * max(0, clearance - signed distance)
    in the frame of the pose interpolated between the two knots."""
    f = free_space_function(4, 5, "weighted")
    q, q_next = np.zeros(3), np.array([0.0, 2.0, 0.0])  # the object moves 2 mm up
    samples = np.array([
        [0.0, -52.0, 0.0, 1.0, 4.5],  # 2 mm below the bottom edge: 4.5 - 2
        [0.0, -52.0, 0.5, 1.0, 4.5],  # half way: the object at y = 1, 3 mm: 4.5 - 3
        [0.0, -40.0, 0.0, 1.0, 4.5],  # 10 mm inside: 4.5 + 10
        [-53.0, -53.0, 0.0, 1.0, 4.5],  # off the corner, 3 sqrt 2 mm: 4.5 - 4.243
        [0.0, -40.0, 0.0, 0.0, 4.5],  # unused (weight 0)
    ])
    rows = np.asarray(f(q, q_next, square, samples.ravel(), 0.3)).ravel()
    np.testing.assert_allclose(rows, [2.5, 1.5, 14.5, 4.5 - 3 * np.sqrt(2), 0.0], atol=1e-9)
    clear = samples.copy()
    clear[:, 1] -= 20.0  # every probe 20 mm further down: outside the clearance
    assert np.all(np.asarray(f(q, q_next, square, clear.ravel(), 0.3)) == 0.0)
    turned = np.asarray(f(np.array([0.0, 0.0, np.pi / 2]), np.array([0.0, 0.0, np.pi / 2]),
                          square, samples[:1].ravel().tolist() * 5, 0.3)).ravel()
    np.testing.assert_allclose(turned, 2.5, atol=1e-9)  # a quarter turn: another edge


def test_convexity_rows_by_hand():
    dented = np.array([[-50.0, -50.0], [50.0, -50.0], [50.0, 50.0], [0.0, 20.0],
                       [-50.0, 50.0]])
    rows = np.asarray(convexity_function(5)(dented)).ravel()
    np.testing.assert_allclose(rows, [0, 0, 0, -np.arctan2(-3000.0, 1600.0), 0], atol=1e-12)
    assert np.all(np.asarray(convexity_function(8)(resample_polygon(
        np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]), 8))) == 0.0)


def test_free_space_term_is_built_only_with_a_positive_weight(short_log):
    log, _, _ = short_log
    data = _data_with_free_space(log)
    off = build(Structure(8, data.n_knots, 25))
    on = build(Structure(8, data.n_knots, 25, optional_terms=("F",)))
    assert "F" not in off.residual_blocks
    assert on.residual_blocks["F"].stop - on.residual_blocks["F"].start == 5 * (
        data.n_knots - 1)
