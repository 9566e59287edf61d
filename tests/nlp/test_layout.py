"""Layout of x (shape, poses, named global scalars) and p (fields the terms declare)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from tactile_nlp.nlp.layout import GLOBALS, Layout, ParamField, Structure, global_scalar
from tactile_nlp.nlp.terms import OBS, STEPS, TAU, WEIGHT_KEYS, parameter_fields


def _layout(free: tuple[str, ...] = ("c",), T: int = 4, k: int = 3) -> Layout:
    return Layout(5, T, k, free, parameter_fields(), WEIGHT_KEYS)


def _data(T: int = 4, k: int = 3) -> SimpleNamespace:
    rng = np.random.default_rng(0)
    return SimpleNamespace(contact=rng.normal(size=(T, 2)), normal=rng.normal(size=(T, 2)),
                           steps=rng.normal(size=(T - 1, k, 6)), travel=rng.random(T - 1))


def test_x_holds_shape_poses_then_free_globals():
    lay = _layout()
    shape = np.arange(10.0).reshape(5, 2)
    poses = 100 + np.arange(12.0).reshape(4, 3)
    x = lay.pack_x(shape, poses, c=38.0)
    assert lay.n_x == 10 + 12 + 1 and lay.global_index("c") == 22
    np.testing.assert_array_equal(x[:5], shape[:, 0])  # all x, then all y
    np.testing.assert_array_equal(x[lay.pose_slice][:3], poses[0])
    s, q, c = lay.unpack_x(x)
    np.testing.assert_array_equal(s, shape)
    np.testing.assert_array_equal(q, poses)
    assert c == 38.0 and lay.global_values(x) == {"c": 38.0}
    fixed = _layout(free=())
    assert fixed.n_x == 22 and fixed.unpack_x(fixed.pack_x(shape, poses))[2] is None
    with pytest.raises(ValueError, match="no free global"):
        fixed.pack_x(shape, poses, radius_offset=1.0)


def test_globals_resolve_per_structure():
    c, mu, off = global_scalar("c"), global_scalar("mu"), global_scalar("probe_offset")
    assert [g.name for g in GLOBALS] == ["c", "mu", "probe_offset"]
    assert c.source(Structure(8, 5, 1)) == "shape"  # c(shape), the chain rule
    assert c.source(Structure(8, 5, 1, lift_c=True)) == "free"  # a variable, constrained
    assert c.source(Structure(8, 5, 1, limit_surface="free")) == "free"
    assert mu.source(Structure(8, 5, 1)) == "parameter"
    assert mu.source(Structure(8, 5, 1, friction="free")) == "free"
    assert off.source(Structure(8, 5, 1)) == "parameter"
    assert off.source(Structure(8, 5, 1, probe_offset="free")) == "free"
    assert Layout.for_structure(Structure(8, 5, 1), (), ()).globals == ()
    assert Layout.for_structure(Structure(8, 5, 1, lift_c=True), (), ()).globals == ("c",)
    every = Structure(8, 5, 1, limit_surface="free", friction="free", probe_offset="free")
    assert Layout.for_structure(every, (), ()).globals == ("c", "mu", "probe_offset")
    with pytest.raises(KeyError, match="known: c, mu, probe_offset"):
        global_scalar("nope")


def test_p_fields_sizes_and_packing():
    lay = _layout()
    T, k = 4, 3
    sizes = {n: sl.stop - sl.start for n, sl in lay.p_fields.items()}
    assert sizes == {"weights": len(WEIGHT_KEYS), "tau": 1, "robust_scale": 1, "mu": 1,
                     "probe_offset": 1, "c_scale": 1, "obs": 4 * T, "steps": 6 * k * (T - 1),
                     "travel": T - 1, "free": 5 * min(k, 5) * (T - 1), "size": 1,
                     "probe_r": 1, "cone_mu": 1, "cone_scale": 1,
                     "motion_scale": T - 1}  # the last four: probe contacts
    assert lay.n_p == sum(sizes.values())
    d = _data()
    w = {k: float(i + 1) for i, k in enumerate(WEIGHT_KEYS)}
    p = lay.pack_p(d, w, tau=0.3, mu=0.25)
    np.testing.assert_array_equal(p[lay.p_fields["weights"]], np.arange(1, len(w) + 1))
    assert p[lay.p_fields["tau"]][0] == 0.3 and p[lay.p_fields["mu"]][0] == 0.25
    assert p[lay.p_fields["robust_scale"]][0] == 1.0  # the field's default
    assert p[lay.p_fields["probe_offset"]][0] == 0.0 and p[lay.p_fields["c_scale"]][0] == 1.0
    np.testing.assert_array_equal(p[lay.p_fields["travel"]], d.travel)
    obs = p[lay.p_fields["obs"]].reshape(T, 4)  # knot-major: column t of a 4 x T matrix
    np.testing.assert_array_equal(obs[2], np.r_[d.contact[2], d.normal[2]])
    steps = p[lay.p_fields["steps"]].reshape(T - 1, k, 6)
    np.testing.assert_array_equal(steps, d.steps)


def test_pack_p_names_what_is_wrong():
    lay = _layout()
    d = _data()
    w = dict.fromkeys(WEIGHT_KEYS, 1.0)
    with pytest.raises(ValueError, match="needs a value"):
        lay.pack_p(d, w, mu=0.25)  # tau has no default
    with pytest.raises(ValueError, match=r"no parameter field \['tua'\]"):
        lay.pack_p(d, w, tua=0.3, mu=0.25)
    with pytest.raises(ValueError, match=r"weights \['S'\] missing"):
        lay.pack_p(d, {k: 1.0 for k in WEIGHT_KEYS if k != "S"}, tau=0.3, mu=0.25)


def test_field_shapes_follow_the_structure():
    s = Structure(8, 10, 25)
    assert STEPS.entry_shape(s) == (150, 1) and STEPS.count(s) == 9
    assert OBS.count(s) == 10 and TAU.count(s) == 1
    assert ParamField("m", "a matrix", shape=(3, 2)).entry_shape(s) == (3, 2)
