"""Tests of the generic settings machinery (tactile_nlp.config.schema) on a small schema of its own:
every kind of field, unknown keys at every level, overrides, the key docs, legacy metadata."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import pytest

from tactile_nlp.config.schema import (
    Exclusive,
    KeyPath,
    apply_overrides,
    fill_legacy_keys,
    identity_omissions,
    key_docs,
    leaf_paths,
    plain,
    read_section,
    render_keys,
    rules,
    setting,
)
from tactile_nlp.config.yaml_io import ProblemError

Color = Literal["red", "green"]


@dataclass(frozen=True)
class Inner:
    """A nested section."""

    size_mm: float = setting(1.0, doc="a size", unit="mm", gt=0, le=10)
    count: int = setting(3, doc="a count", ge=1)
    level: int = setting(0, doc="added later, inert at 0", legacy=0)


@dataclass(frozen=True)
class Required:
    """A section with a required key."""

    a: float = setting(doc="semi-axis", unit="mm", gt=0)
    b: float = setting(2.0, doc="other", gt=0)


def _flag_needs_limit(values: dict[str, Any], at: KeyPath) -> None:
    if values["flag"] and values["limit"] is None:
        raise at.problem("flag needs a limit")


def _no_shouting(options: dict, at: KeyPath) -> dict:
    for k in options:
        if k.isupper():
            raise (at / k).expected("a lower-case option name", k)
    return options


def _n_is_zero(root: Any) -> bool:
    return root.n == 0


@rules(Exclusive(("left", "right")), _flag_needs_limit)
@dataclass(frozen=True)
class Toy:
    """A root section with every kind of key."""

    ratio: float = setting(0.5, doc="a ratio", ge=0, lt=1)
    n: int = setting(2, doc="an integer", ge=0, le=5)
    flag: bool = setting(False, doc="a flag")
    color: Color = setting("red", doc="a choice")
    limit: float | None = setting(None, doc="nullable", unit="mm", gt=0)
    pair: tuple[float, float] = setting((0.0, 1.0), doc="a pair", shape="[lo, hi]")
    points: tuple[tuple[float, float], ...] = setting((), doc="a list", shape="[x, y]")
    size: float | Literal["auto"] = setting("auto", doc="number or auto", gt=0)
    inner: Inner = setting(default_factory=Inner, doc="a section")
    left: Inner | None = setting(default_factory=Inner, doc="alternative a")
    right: str | None = setting(None, doc="alternative b")
    extra: dict[str, Any] = setting(default_factory=dict, doc="free", check=_no_shouting)
    old: int = setting(0, doc="added later, inert at 0", legacy=0)
    threads: int = setting(1, doc="a resource", resource=True)
    changed: bool = setting(True, doc="added later, on", legacy=False, legacy_equivalent=_n_is_zero)


def read(d: Any, cls: type = Toy) -> Any:
    return read_section(cls, d, KeyPath("t.yaml"))


def error(d: Any, cls: type = Toy) -> str:
    with pytest.raises(ProblemError) as ei:
        read(d, cls)
    return str(ei.value)


def test_defaults() -> None:
    assert read({}) == Toy() and read(None) == Toy()


def test_number_with_bounds() -> None:
    t = read({"ratio": 0})
    assert t.ratio == 0.0 and isinstance(t.ratio, float)
    assert error({"ratio": 1}) == "t.yaml: ratio: expected a number >= 0 and < 1, got 1"
    for bad in (True, "x", float("nan"), -0.1):
        assert "ratio: expected a number >= 0 and < 1" in error({"ratio": bad})


def test_integer() -> None:
    assert read({"n": 5}).n == 5
    for bad in (2.0, True, 6, -1, "2"):
        assert "n: expected an integer >= 0 and <= 5" in error({"n": bad})


def test_bool_and_choice() -> None:
    assert read({"flag": True, "limit": 1}).flag is True
    assert "flag: expected true or false, got 1" in error({"flag": 1})
    assert read({"color": "green"}).color == "green"
    assert "color: expected one of red | green, got 'blue'" in error({"color": "blue"})
    assert "color: expected one of red | green" in error({"color": 3})


def test_nullable() -> None:
    assert read({"limit": None}).limit is None
    assert read({"limit": 2}).limit == 2.0
    assert "limit: expected null or a number > 0, got 0" in error({"limit": 0})


def test_fixed_and_variable_tuples() -> None:
    assert read({"pair": [1, 2]}).pair == (1.0, 2.0)
    assert "pair: expected a list of 2 numbers [lo, hi], got [1]" in error({"pair": [1]})
    assert "pair[1]: expected a number, got 'a'" in error({"pair": [1, "a"]})
    assert read({"points": [[0, 1], [2, 3]]}).points == ((0.0, 1.0), (2.0, 3.0))
    assert read({"points": None}).points == ()  # null for a list: its default
    assert "points[1]: expected a list of 2 numbers [x, y]" in error({"points": [[0, 1], [2]]})
    assert "points[0][1]: expected a number" in error({"points": [[0, "y"]]})
    assert "points: expected a list" in error({"points": 5})


def test_union_of_number_and_word() -> None:
    assert read({"size": 3}).size == 3.0 and read({"size": "auto"}).size == "auto"
    for bad in ("big", -1, None):
        assert "size: expected a number > 0 or 'auto'" in error({"size": bad})


def test_nested_section() -> None:
    assert read({"inner": {"size_mm": 2}}).inner == Inner(2.0, 3)
    assert read({"inner": None}).inner == Inner()
    assert "inner: expected a mapping, got 5" in error({"inner": 5})
    assert "inner.size_mm: expected a number > 0 and <= 10, got 11" in error(
        {"inner": {"size_mm": 11}}
    )


def test_required_key() -> None:
    assert read({"a": 1}, Required) == Required(1.0, 2.0)
    msg = error({"b": 1}, Required)
    assert "t.yaml: a: missing required key: expected a number > 0 (semi-axis)" == msg


def test_unknown_keys_at_every_level() -> None:
    msg = error({"bogus": 1})
    assert msg.startswith("t.yaml: bogus: unknown key 'bogus'; allowed keys: ratio, n, flag,")
    assert "inner.colour: unknown key 'colour'; allowed keys: size_mm, count, level" in error(
        {"inner": {"colour": 1}}
    )
    assert "left.x: unknown key 'x'" in error({"left": {"x": 1}})
    assert read({"extra": {"anything": 1}}).extra == {"anything": 1}  # a free mapping


def test_a_misspelt_key_is_named_with_the_nearest_valid_one() -> None:
    """A typo says which key was meant (difflib's nearest, case ignored), in the file and in
    an override; a key near nothing gets no guess."""
    assert ("t.yaml: raito: unknown key 'raito'; did you mean 'ratio'? allowed keys: ratio, n,"
            in error({"raito": 0.2}))
    assert "inner.Size_MM: unknown key 'Size_MM'; did you mean 'size_mm'?" in error(
        {"inner": {"Size_MM": 1}})
    assert "did you mean" not in error({"bogus": 1})
    with pytest.raises(ProblemError) as ei:
        apply_overrides(Toy, {}, ["inner.cuont=2"], "t.yaml")
    assert ("override 'inner.cuont=2': unknown key 'cuont' under inner; did you mean 'count'? "
            "allowed: size_mm, count, level") in str(ei.value)
    with pytest.raises(KeyError) as ki:
        render_keys(Toy, "inner.levl")
    assert ki.value.args[0] == "did you mean 'inner.level'? "


def test_exclusive_keys() -> None:
    t = read({"right": "r.csv"})
    assert t.left is None and t.right == "r.csv"
    assert read({}).left == Inner() and read({}).right is None
    assert read({"left": None, "right": None}) == Toy()  # null: not given
    assert read({"left": {"count": 7}}).left == Inner(1.0, 7)
    assert "t.yaml: top level: give exactly one of 'left' / 'right', not both" in error(
        {"left": {}, "right": "r.csv"}
    )
    assert "right" not in plain(Toy()) and "left" not in plain(t)


def test_rules_and_checks() -> None:
    assert error({"flag": True}) == "t.yaml: top level: flag needs a limit"
    assert "extra.LOUD: expected a lower-case option name" in error({"extra": {"LOUD": 1}})
    assert "extra: expected a mapping, got [1]" in error({"extra": [1]})


def test_plain_round_trip() -> None:
    t = read(
        {"ratio": 0.1, "flag": True, "limit": 3, "points": [[1, 2]], "size": 4,
         "inner": {"count": 9}, "right": "x", "extra": {"a": "b"}}
    )
    d = plain(t)
    assert d["points"] == [[1.0, 2.0]] and d["inner"] == {"size_mm": 1.0, "count": 9, "level": 0}
    assert read(d) == t


def test_overrides_of_every_kind() -> None:
    base = {"inner": {"count": 4}, "left": {"size_mm": 2}}
    sets = [
        "ratio=0.25", "n=4", "flag=true", "color=green", "limit=null", "limit=2",
        "pair=[3, 4]", "points=[[1, 2], [3, 4]]", "size=auto", "inner.size_mm=5",
        "extra.mu_strategy=adaptive", "right=r.csv",
    ]
    out = apply_overrides(Toy, base, sets, "t.yaml")
    assert base == {"inner": {"count": 4}, "left": {"size_mm": 2}}  # not mutated
    assert "left" not in out  # setting one exclusive key drops the other
    t = read(out)
    assert (t.ratio, t.n, t.flag, t.color, t.limit) == (0.25, 4, True, "green", 2.0)
    assert t.pair == (3.0, 4.0) and t.points == ((1.0, 2.0), (3.0, 4.0)) and t.size == "auto"
    assert t.inner == Inner(5.0, 4, 0) and t.extra == {"mu_strategy": "adaptive"}
    assert t.right == "r.csv" and t.left is None
    whole = apply_overrides(Toy, {"right": "x"}, ["left={size_mm: 3}"], "t.yaml")
    assert whole == {"left": {"size_mm": 3}}
    assert read(apply_overrides(Toy, {}, ["inner={count: 2}"], "t.yaml")).inner == Inner(1.0, 2)


@pytest.mark.parametrize(
    ("override", "fragment"),
    [
        ("bogus=1", "t.yaml: bogus: override 'bogus=1': unknown key 'bogus' under top level; "
         "allowed: ratio, n,"),
        ("inner.colour=1", "inner.colour: override 'inner.colour=1': unknown key 'colour' under "
         "inner; allowed: size_mm, count, level"),
        ("ratio.x=1", "ratio.x: override 'ratio.x=1': unknown key 'x' under ratio; allowed: "
         "none (a value)"),
        ("ratio", "override 'ratio': expected key.path=value"),
        ("=1", "expected key.path=value"),
        ("ratio=[1", "ratio: override 'ratio=[1': invalid YAML value"),
        ("inner.count=2", "inner: override 'inner.count=2': expected a mapping here, got 5"),
    ],
)
def test_override_errors(override: str, fragment: str) -> None:
    with pytest.raises(ProblemError) as ei:
        apply_overrides(Toy, {"inner": 5}, [override], "t.yaml")
    assert fragment in str(ei.value)


def test_override_values_are_checked_when_read() -> None:
    out = apply_overrides(Toy, {}, ["inner.size_mm=20"], "t.yaml")
    assert "inner.size_mm: expected a number > 0 and <= 10, got 20" in error(out)


def test_key_docs_and_render() -> None:
    docs = {k.path: k for k in key_docs(Toy)}
    assert list(docs)[:3] == ["ratio", "n", "flag"]
    assert docs["inner"].section and "inner.size_mm" in docs and "left.count" in docs
    assert docs["left"].alternative_to == "right" and docs["right"].alternative_to == "left"
    assert docs["limit"].type == "null or a number > 0" and docs["limit"].unit == "mm"
    assert docs["pair"].default == "[0.0, 1.0]" and docs["color"].default == "red"
    assert docs["extra"].default == "{}" and not docs["extra"].section
    assert next(key_docs(Required)).default == "(required)"
    assert "inner" not in leaf_paths(Toy) and "inner.count" in leaf_paths(Toy)
    text = render_keys(Toy)
    assert "inner.size_mm = 1.0\n    a size  [a number > 0 and <= 10; in mm]" in text
    assert "left: section; instead of right" in text
    assert "size = auto\n    number or auto  [a number > 0 or 'auto']" in text
    only = render_keys(Toy, "inner")
    assert only.splitlines()[0] == "inner: section" and "ratio" not in only
    assert "left.count" not in only and "inner.count = 3" in only
    assert render_keys(Required).startswith("a: required\n    semi-axis  [a number > 0; in mm]")
    with pytest.raises(KeyError):
        render_keys(Toy, "inn")  # a prefix is whole key names


def test_legacy_metadata() -> None:
    """A key missing from settings an older version stored is filled in where the current
    value is its legacy value, or its legacy_equivalent says the default acts as it."""
    base = Toy(n=0)
    stored = plain(base)
    del stored["old"], stored["changed"], stored["inner"]  # as a version without them wrote it
    filled = fill_legacy_keys(stored, base)
    assert filled is not None and filled["inner"] == {"level": 0}  # a missing section too
    assert read(filled) == base  # old and inner.level at 0; changed on, but n == 0: as off
    assert "inner" not in stored  # not mutated
    assert fill_legacy_keys(stored, Toy(n=0, old=3)) is None  # old=3 is not what it computed
    older = plain(Toy(n=2))
    del older["changed"]
    assert fill_legacy_keys(older, Toy(n=2)) is None  # changed on, and at n=2 it matters
    at_legacy = Toy(n=2, changed=False)
    assert read(fill_legacy_keys(older, at_legacy)) == at_legacy  # what the old version did
    assert fill_legacy_keys(plain(Toy(n=2)), Toy(n=2)) == plain(Toy(n=2))  # nothing missing
    no_ratio = {k: v for k, v in plain(Toy()).items() if k != "ratio"}
    assert fill_legacy_keys(no_ratio, Toy()) == no_ratio  # no legacy metadata: its default


def test_identity_omissions() -> None:
    assert identity_omissions(Toy()) == [("inner", "level"), ("left", "level"), ("old",),
                                         ("threads",)]
    right = Toy(old=1, changed=False, right="r", left=None, inner=Inner(level=2))
    assert identity_omissions(right) == [("threads",), ("changed",)]
