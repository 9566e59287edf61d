"""Settings declared once: a dataclass field is a YAML key, and everything else derives from it.

A settings section is a frozen dataclass; each field is declared with :func:`setting`, which
stores the key's doc, unit, bounds and validators in the field's metadata. Its type gives
the rest: ``float`` (a number), ``int``, ``bool``, ``str``, ``Literal[...]`` (choices),
``X | None`` (nullable), ``tuple[float, float]`` (a fixed-length list), ``tuple[X, ...]``
(a list), ``dict[str, Any]`` (a free mapping) and a dataclass (a nested section). From these
declarations this module derives, for any root section class:

- :func:`read_section`: the strict reader (unknown keys, types, bounds, exclusive keys);
- :func:`plain`: the JSON-able dict of a settings object (what ``Problem.to_dict`` returns);
- :func:`apply_overrides`: ``key.path=value`` overrides checked against the schema;
- :func:`key_docs` / :func:`render_keys`: the documentation of every key;
- :func:`fill_legacy_keys` and :func:`identity_omissions`: how results written by a
  version without some key are kept (``legacy`` metadata) and what a case's identity leaves
  out (``resource`` keys, keys at their legacy value or acting as it: ``legacy_when``).

Rules that span fields (a gap must end before the last step) are functions attached to the
section with :func:`rules`; keys of which only one may be given are declared with
:class:`Exclusive`. Errors are :class:`ProblemError`; their message names the file, the key
path and what was expected.
"""

from __future__ import annotations

import copy
import difflib
import json
import math
import types
import typing
from collections.abc import Callable, Iterator
from dataclasses import MISSING, Field, dataclass, field, fields, is_dataclass
from functools import cache
from typing import Any, Literal, get_args, get_origin

import yaml

from tactile_nlp.config.yaml_io import ProblemError, got, yaml_load


class _Unset:
    """Marks a metadata value that was not given (dataclasses reserve MISSING)."""

    def __repr__(self) -> str:
        return "UNSET"


UNSET: Any = _Unset()


@dataclass(frozen=True)
class Setting:
    """What the schema knows about one key besides its type and default (field metadata)."""

    doc: str  # one line: what the key does
    unit: str | None = None  # "mm", "rad", "deg", "%", ... (shown in the docs)
    gt: float | None = None  # bounds of a number or integer (of its numeric alternative)
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    shape: str | None = None  # meaning of a fixed-length list (or of a list's entries)
    min_items: int = 0  # fewest entries of a variable-length list
    expect: str | None = None  # the expectation in errors where the generic one says too little
    check: Callable[[Any, KeyPath], Any] | None = None  # custom check after the generic one
    legacy: Any = UNSET  # the value a version without this key behaved as
    legacy_equivalent: Callable[[Any], bool] | None = None  # root -> default acts as legacy
    # root -> the key's value acts as its legacy value in this root, so results keep their
    # case id too (e.g. an "auto" that resolves to the old behaviour for simulated data)
    legacy_when: Callable[[Any], bool] | None = None
    resource: bool = False  # chooses machine resources, not numbers (not part of a case's id)
    default_doc: str | None = None  # how the docs show a default given elsewhere


def setting(
    default: Any = MISSING, *, doc: str, default_factory: Any = MISSING, **meta: Any
) -> Any:
    """A dataclass field that is a YAML key: ``setting(5.0, doc="probe radius", unit="mm",
    gt=0)``. Without a default the key is required; nested sections pass ``default_factory``.
    Keyword arguments are the attributes of :class:`Setting`."""
    md = {"setting": Setting(doc=doc, **meta)}
    if default_factory is not MISSING:
        return field(default_factory=default_factory, metadata=md)
    return field(default=default, metadata=md)


@dataclass(frozen=True)
class Exclusive:
    """Keys of a section of which at most one may be given (null counts as not given); the
    first is used when neither is. The other one's value is None."""

    keys: tuple[str, str]


Rule = Callable[[dict[str, Any], "KeyPath"], None]  # parsed values of a section, its path


def rules(*items: Exclusive | Rule) -> Callable[[type], type]:
    """Class decorator attaching exclusive keys and cross-field checks to a section."""

    def attach(cls: type) -> type:
        cls.__setting_rules__ = tuple(items)  # type: ignore[attr-defined]
        return cls

    return attach


def _rules(cls: type) -> tuple[Any, ...]:
    return tuple(getattr(cls, "__setting_rules__", ()))


def _exclusives(cls: type) -> list[Exclusive]:
    return [r for r in _rules(cls) if isinstance(r, Exclusive)]


# --------------------------------------------------------------------------------------------
# Key paths and errors
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class KeyPath:
    """Where a value is: the file it came from and its key path (list indices as ``[i]``)."""

    source: str
    parts: tuple[str, ...] = ()

    def __truediv__(self, part: str) -> KeyPath:
        return KeyPath(self.source, self.parts + (part,))

    def key(self) -> str:
        out = ""
        for p in self.parts:
            out += p if not out or p.startswith("[") else "." + p
        return out or "top level"

    def problem(self, message: str) -> ProblemError:
        """An error at this path with a free message."""
        return ProblemError(self.source, self.key(), message)

    def expected(self, expectation: str, value: Any) -> ProblemError:
        """An error at this path: ``expected <expectation>, got <value>``."""
        return self.problem(f"expected {expectation}, got {got(value)}")


# --------------------------------------------------------------------------------------------
# Fields of a section, and what their types mean
# --------------------------------------------------------------------------------------------


@cache
def keys_of(cls: type) -> tuple[tuple[Field, Any, Setting], ...]:
    """The YAML keys of a section: (field, resolved type, Setting), in declaration order.
    Fields without :func:`setting` metadata (e.g. a problem's ``base_dir``) are not keys."""
    hints = typing.get_type_hints(cls)
    return tuple(
        (f, hints[f.name], f.metadata["setting"]) for f in fields(cls) if "setting" in f.metadata
    )


def _is_union(tp: Any) -> bool:
    return get_origin(tp) in (typing.Union, types.UnionType)


def _section_of(tp: Any) -> type | None:
    """The section class of a type (``Spec`` or ``Spec | None``), or None for a value."""
    if is_dataclass(tp):
        return tp  # type: ignore[return-value]
    if _is_union(tp):
        found = [a for a in get_args(tp) if is_dataclass(a)]
        return found[0] if found else None
    return None


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def number_text(b: float) -> str:
    """A bound as messages show it: ``0.25``, ``500``, ``1000000``, ``4294967295``, ``1e9``,
    ``1e-5`` (integers exactly, but for powers of ten from 1e7 up)."""
    short = f"{b:g}".replace("e+0", "e").replace("e+", "e").replace("e-0", "e-")
    if float(b).is_integer() and abs(b) < 1e16 and not (abs(b) >= 1e7 and short.startswith(
            ("1e", "-1e"))):
        return str(int(b))
    return short


def _range_text(s: Setting | None) -> str:
    if s is None:
        return ""
    ops = ((">", s.gt), (">=", s.ge), ("<", s.lt), ("<=", s.le))
    return " and ".join(f"{op} {number_text(b)}" for op, b in ops if b is not None)


def _in_range(v: float, s: Setting | None) -> bool:
    if s is None:
        return True
    return not (
        (s.gt is not None and not v > s.gt)
        or (s.ge is not None and not v >= s.ge)
        or (s.lt is not None and not v < s.lt)
        or (s.le is not None and not v <= s.le)
    )


def describe(tp: Any, s: Setting | None = None) -> str:
    """What a value of this type must be, e.g. ``a number > 0`` (errors and docs)."""
    if s is not None and s.expect:
        return s.expect
    return _describe(tp, s)


def _describe(tp: Any, s: Setting | None) -> str:
    rng = _range_text(s)
    origin = get_origin(tp)
    if tp is bool:
        return "true or false"
    if tp in (int, float):
        return ("an integer" if tp is int else "a number") + (f" {rng}" if rng else "")
    if tp is str:
        return "a non-empty string"
    if tp is type(None):
        return "null"
    if origin is Literal:
        choices = get_args(tp)
        return repr(choices[0]) if len(choices) == 1 else "one of " + " | ".join(choices)
    if _is_union(tp):  # null first: "null or a number > 0"
        alts = sorted(get_args(tp), key=lambda a: a is not type(None))
        return " or ".join(_describe(a, s) for a in alts)
    if origin is tuple:
        args = get_args(tp)
        shape = f" {s.shape}" if s is not None and s.shape else ""
        if len(args) == 2 and args[1] is Ellipsis:
            least = f" >= {s.min_items}" if s is not None and s.min_items else ""
            return f"a list of{least} entries, each {_describe(args[0], s)}"
        noun = "integers" if all(a is int for a in args) else "numbers"
        return f"a list of {len(args)} {noun}{shape}"
    if origin is dict or is_dataclass(tp):
        return "a mapping"
    return "a value"


# --------------------------------------------------------------------------------------------
# Reading: a mapping (as read from YAML) -> a settings object
# --------------------------------------------------------------------------------------------


def _default(f: Field) -> Any:
    if f.default_factory is not MISSING:  # type: ignore[misc]
        return f.default_factory()  # type: ignore[misc]
    return f.default


def did_you_mean(key: str, names: list[str]) -> str:
    """"did you mean 'x'? " for the valid key nearest to a misspelt one (difflib's ratio at
    least 0.6, case ignored), else "": a typo is named with its fix, not only refused."""
    lower = {n.lower(): n for n in names}
    near = difflib.get_close_matches(str(key).lower(), list(lower), n=1, cutoff=0.6)
    return f"did you mean {lower[near[0]]!r}? " if near else ""


def read_section(cls: type, d: Any, at: KeyPath, **extra: Any) -> Any:
    """Validate the mapping ``d`` as the section ``cls`` at ``at`` and build it; missing keys
    take their defaults. ``extra``: fields that are not keys (e.g. a problem's ``source``)."""
    if d is None:
        d = {}
    if not isinstance(d, dict):
        raise at.expected("a mapping", d)
    keys = keys_of(cls)
    names = [f.name for f, _, _ in keys]
    for k in d:
        if k not in names:
            raise (at / str(k)).problem(
                f"unknown key {str(k)!r}; {did_you_mean(str(k), names)}"
                f"allowed keys: {', '.join(names)}"
            )
    inactive: set[str] = set()
    exclusive = {k for ex in _exclusives(cls) for k in ex.keys}
    for ex in _exclusives(cls):
        a, b = ex.keys
        given = [k for k in ex.keys if d.get(k) is not None]
        if len(given) == 2:
            raise at.problem(f"give exactly one of {a!r} / {b!r}, not both")
        inactive.add(b if (given or [a])[0] == a else a)
    values: dict[str, Any] = {}
    for f, tp, s in keys:
        if f.name in inactive:
            values[f.name] = None
        elif f.name in d and (d[f.name] is not None or not _null_is_default(tp, f.name, exclusive)):
            values[f.name] = read_value(tp, s, d[f.name], at / f.name)
        elif f.default is MISSING and f.default_factory is MISSING:  # type: ignore[misc]
            raise (at / f.name).problem(
                f"missing required key: expected {describe(tp, s)} ({s.doc})"
            )
        else:
            values[f.name] = _default(f)
    for rule in _rules(cls):
        if not isinstance(rule, Exclusive):
            rule(values, at)
    return cls(**values, **extra)


def _null_is_default(tp: Any, name: str, exclusive: set[str]) -> bool:
    """null for a section, a variable-length list, a mapping or an exclusive key means its
    default (null for a nullable key is the value null)."""
    if name in exclusive:
        return True
    if _is_union(tp):
        return False
    args = get_args(tp)
    variable = get_origin(tp) is tuple and len(args) == 2 and args[1] is Ellipsis
    return is_dataclass(tp) or get_origin(tp) is dict or variable


def read_value(tp: Any, s: Setting | None, v: Any, at: KeyPath) -> Any:
    """Validate one value against its type and setting; returns it in the dataclass's form
    (numbers as float, lists as tuples)."""
    value = _read(tp, s, v, at)
    if s is not None and s.check is not None:
        value = s.check(value, at)
    return value


def _read(tp: Any, s: Setting | None, v: Any, at: KeyPath) -> Any:
    origin = get_origin(tp)
    if is_dataclass(tp):
        return read_section(tp, v, at)  # type: ignore[arg-type]
    if _is_union(tp):
        return _read_union(tp, s, v, at)
    if origin is tuple:
        return _read_list(tp, s, v, at)
    if origin is dict:
        if not isinstance(v, dict):
            raise at.expected(describe(tp, s), v)
        return dict(v)
    ok = _scalar_ok(tp, s, v)
    if not ok:
        raise at.expected(describe(tp, s), v)
    return float(v) if tp is float else v


def _scalar_ok(tp: Any, s: Setting | None, v: Any) -> bool:
    if tp is bool:
        return isinstance(v, bool)
    if tp is float:
        return _is_num(v) and math.isfinite(v) and _in_range(v, s)
    if tp is int:
        return isinstance(v, int) and not isinstance(v, bool) and _in_range(v, s)
    if tp is str:
        return isinstance(v, str) and bool(v.strip())
    if tp is type(None):
        return v is None
    if get_origin(tp) is Literal:
        return isinstance(v, str) and v in get_args(tp)
    return True  # Any


def _read_union(tp: Any, s: Setting | None, v: Any, at: KeyPath) -> Any:
    """The first alternative that accepts ``v``. A mapping or list whose entry fails is
    reported by the alternative of that kind (its error names the entry); else the union."""
    container_error: ProblemError | None = None
    for alt in get_args(tp):
        try:
            return _read(alt, s, v, at)
        except ProblemError as exc:
            kind = get_origin(alt)
            if (isinstance(v, dict) and (is_dataclass(alt) or kind is dict)) or (
                isinstance(v, (list, tuple)) and kind is tuple
            ):
                container_error = container_error or exc
    if container_error is not None and container_error.key != at.key():
        raise container_error
    raise at.expected(describe(tp, s), v)


def _read_list(tp: Any, s: Setting | None, v: Any, at: KeyPath) -> tuple:
    args = get_args(tp)
    if len(args) == 2 and args[1] is Ellipsis:
        least = s.min_items if s is not None else 0
        if not isinstance(v, (list, tuple)) or len(v) < least:
            raise at.expected(describe(tp, s), v)
        item = Setting(doc="", shape=s.shape) if s is not None else None
        return tuple(_read(args[0], item, x, at / f"[{i}]") for i, x in enumerate(v))
    if not isinstance(v, (list, tuple)) or len(v) != len(args):
        raise at.expected(describe(tp, s), v)
    return tuple(_read(a, None, x, at / f"[{i}]") for i, (a, x) in enumerate(zip(args, v)))


# --------------------------------------------------------------------------------------------
# Writing: a settings object -> a plain dict
# --------------------------------------------------------------------------------------------


def plain(x: Any) -> Any:
    """A settings object as a JSON-able dict (tuples -> lists), keys only; of two exclusive
    keys only the one in use is written."""
    if is_dataclass(x) and not isinstance(x, type):
        cls = type(x)
        skip = {k for ex in _exclusives(cls) for k in ex.keys if getattr(x, k) is None}
        return {f.name: plain(getattr(x, f.name)) for f, _, _ in keys_of(cls) if f.name not in skip}
    if isinstance(x, (tuple, list)):
        return [plain(i) for i in x]
    if isinstance(x, dict):
        return {str(k): plain(v) for k, v in x.items()}
    return x


# --------------------------------------------------------------------------------------------
# Overrides
# --------------------------------------------------------------------------------------------


def _check_override_path(
    root: type, parts: tuple[str, ...], text: str, source: str
) -> type | None:
    """Walk ``parts`` through the schema; returns the section holding the last key (None
    when the last key is inside a free mapping)."""
    cls: type | None = root
    parent: type | None = root
    for i, k in enumerate(parts):
        if cls is None:  # below a value
            allowed = "allowed: none (a value)"
        else:
            by_name = {f.name: tp for f, tp, _ in keys_of(cls)}
            if k in by_name:
                parent = cls
                tp = by_name[k]
                if get_origin(tp) is dict:  # a free mapping: any key below
                    return parent if i == len(parts) - 1 else None
                cls = _section_of(tp)
                continue
            allowed = did_you_mean(k, list(by_name)) + "allowed: " + ", ".join(by_name)
        where = ".".join(parts[:i]) or "top level"
        raise ProblemError(
            source,
            ".".join(parts[: i + 1]),
            f"override {text!r}: unknown key {k!r} under {where}; {allowed}",
        )
    return parent


def apply_overrides(root: type, d: dict, overrides: list[str], source: str) -> dict:
    """A deep copy of ``d`` with ``key.path=value`` overrides (YAML values) applied; each key
    path is checked against the schema of ``root`` (the values are checked when read).

    Setting one of two exclusive keys (``data.log=x.csv``) drops the other (``data.simulate``).
    """
    out = copy.deepcopy(d)
    for ov in overrides:
        key, sep, text = ov.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ProblemError(source, "", f"override {ov!r}: expected key.path=value")
        parts = tuple(key.split("."))
        section = _check_override_path(root, parts, ov, source)
        try:
            value = yaml_load(text) if text.strip() else None
        except yaml.YAMLError as exc:
            why = getattr(exc, "problem", None) or str(exc)
            raise ProblemError(source, key, f"override {got(ov)}: invalid YAML value: "
                               f"{why}") from exc
        target: Any = out
        for i, k in enumerate(parts[:-1]):
            nxt = target.get(k)
            if not isinstance(nxt, dict):
                if nxt is not None:
                    raise ProblemError(
                        source,
                        ".".join(parts[: i + 1]),
                        f"override {ov!r}: expected a mapping here, got {got(nxt)}",
                    )
                nxt = target[k] = {}
            target = nxt
        target[parts[-1]] = value
        for ex in _exclusives(section) if section is not None else ():
            if parts[-1] in ex.keys:
                target.pop(ex.keys[1] if parts[-1] == ex.keys[0] else ex.keys[0], None)
    return out


# --------------------------------------------------------------------------------------------
# Documentation of every key
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class KeyDoc:
    """One key of the schema, as the docs show it."""

    path: str  # dotted key path
    type: str  # what a value must be, e.g. "a number > 0"
    default: str  # the default, as YAML
    unit: str | None
    doc: str
    section: bool  # a section (its keys follow) rather than a value
    alternative_to: str | None = None  # the exclusive partner key, if any


def _yaml_text(v: Any) -> str:
    if v is MISSING:
        return "(required)"
    if is_dataclass(v):
        return "(section)"
    return json.dumps(plain(v)) if not isinstance(v, str) else v


def key_docs(root: type, prefix: tuple[str, ...] = ()) -> Iterator[KeyDoc]:
    """Every key below the section ``root`` (sections first, then their keys), in order."""
    partner = {k: ex.keys[1 - i] for ex in _exclusives(root) for i, k in enumerate(ex.keys)}
    for f, tp, s in keys_of(root):
        path = prefix + (f.name,)
        sub = _section_of(tp)
        shown = f"({s.default_doc})" if s.default_doc else _yaml_text(_default(f))
        yield KeyDoc(
            ".".join(path), "a mapping" if sub else describe(tp, s), shown, s.unit, s.doc,
            sub is not None, ".".join(prefix + (partner[f.name],)) if f.name in partner else None,
        )
        if sub is not None:
            yield from key_docs(sub, path)


def leaf_paths(root: type) -> list[str]:
    """The dotted paths of all value keys (not sections) of the schema."""
    return [k.path for k in key_docs(root) if not k.section]


def render_keys(root: type, prefix: str = "") -> str:
    """Text documentation of every key whose path is ``prefix`` or below it: path, default
    and unit, then the doc and what a value must be. Raises KeyError when no key matches."""
    p = prefix.strip().rstrip(".")
    lines = []
    for k in key_docs(root):
        if p and not (k.path == p or k.path.startswith(p + ".")):
            continue
        alt = f"; instead of {k.alternative_to}" if k.alternative_to else ""
        if k.section:
            lines += [f"{k.path}: section{alt}", f"    {k.doc}"]
            continue
        unit = f"; in {k.unit}" if k.unit else ""
        head = f"{k.path}: required" if k.default == "(required)" else f"{k.path} = {k.default}"
        lines += [head, f"    {k.doc}  [{k.type}{unit}{alt}]"]
    if not lines:
        raise KeyError(did_you_mean(p, [k.path for k in key_docs(root)]))
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# Results written by older versions; what a case's identity leaves out
# --------------------------------------------------------------------------------------------


def _declared(
    obj: Any, prefix: tuple[str, ...] = ()
) -> Iterator[tuple[tuple[str, ...], Any, Setting]]:
    """(path, value, Setting) of every key in use in a settings object, sections included."""
    cls = type(obj)
    skip = {k for ex in _exclusives(cls) for k in ex.keys if getattr(obj, k) is None}
    for f, _, s in keys_of(cls):
        if f.name in skip:
            continue
        value = getattr(obj, f.name)
        yield prefix + (f.name,), value, s
        if is_dataclass(value):
            yield from _declared(value, prefix + (f.name,))


def _has_path(d: Any, path: tuple[str, ...]) -> bool:
    for k in path:
        if not isinstance(d, dict) or k not in d:
            return False
        d = d[k]
    return True


def _at_legacy(value: Any, s: Setting, root: Any) -> bool:
    if s.legacy is UNSET:
        return False
    return plain(value) == plain(s.legacy) or (s.legacy_when is not None and s.legacy_when(root))


def fill_legacy_keys(stored: dict, obj: Any) -> dict | None:
    """Settings stored by an older version (a dict that may lack keys added since), with each
    missing key that has ``legacy`` metadata filled in as ``obj`` has it, where that is what
    the older version computed: ``obj``'s value is the legacy value or, by the key's
    ``legacy_equivalent``, acts as it for ``obj``. None where a missing key's value in ``obj``
    would compute something else. Keys without ``legacy`` are left missing: reading the dict
    gives them their defaults, which reproduce the old behaviour."""
    out = copy.deepcopy(stored)
    for path, value, s in _declared(obj):
        if s.legacy is UNSET or _has_path(stored, path):
            continue
        if not (_at_legacy(value, s, obj)
                or (s.legacy_equivalent and s.legacy_equivalent(obj))):
            return None
        node = out
        for k in path[:-1]:
            node = node.setdefault(k, {})
            if not isinstance(node, dict):
                return None
        node[path[-1]] = plain(value)
    return out


def identity_omissions(obj: Any) -> list[tuple[str, ...]]:
    """Key paths left out of a settings object's identity (a sweep case's id and stored
    settings): ``resource`` keys (they do not change the numbers) and keys at their legacy
    value (a version without the key computed the same, so its results keep their id)."""
    declared = list(_declared(obj))
    out = [p for p, v, s in declared if s.resource or _at_legacy(v, s, obj)]
    omitted = set(out)
    for p, v, _ in reversed(declared):  # sections bottom-up: one left empty goes too
        if is_dataclass(v) and p not in omitted:
            inner = [q for q, _, _ in declared if len(q) == len(p) + 1 and q[: len(p)] == p]
            if inner and all(q in omitted for q in inner):
                omitted.add(p)
                out.append(p)
    return out
