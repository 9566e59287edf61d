"""The settings of the solves a calibration was made under, recorded in a physics profile.

A calibration holds only for solves made as its own were. A profile records this twice,
for two things it calibrates, with one type (:class:`SolveSettings`):

- ``calibrated_with``: the cost and motion model the physics (c_scale, mu_c, the probe
  offset) was fitted under (:func:`tactile_nlp.estimate.calibrate.physics_keys`). A problem
  that uses the profile gets each of them it does not set itself, and a warning for each it
  sets otherwise
  (:func:`tactile_nlp.config.problem.problem_from_dict`): a hand-written real-push problem
  at the schema's weights is solved under another cost than the one the physics was fitted
  under.
- ``model_error.sized_with``: the settings a model-error level's ratio of error to band
  depends on (:data:`LEVEL_KEYS`). On the real pushes, a push solved with contacts from the
  probe, its own offset and the cone's Cauchy loss misses the Vicon by about half as much as
  the same push solved with fixed contacts and the offset known
  (results/uncertainty_level_config.md), so a level sized on the one is too wide on the
  other; a solve made otherwise than the level's is warned (:meth:`SolveSettings.differences`).

A record maps problem-file keys (``estimation.motion``) to the value the solves had, or, for
a level pooled over solves made in several ways, to the sorted list of their values (any of
them holds). Profiles written before the level's record was spelled so give its keys without
``estimation.`` (``motion``); they are read as the same keys.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Mapping
from typing import Any

PREFIX = "estimation."
# the settings that change how an estimate's error relates to its robust band (the
# estimator's structure, not its tolerances): what a model-error level is sized with
LEVEL_KEYS = tuple(PREFIX + k for k in (
    "mode", "motion", "contacts", "cone_direction", "cone_robust", "limit_surface", "robust",
    "physics.c", "physics.mu_c", "physics.probe_offset", "uncertainty.method"))


class SettingsError(ValueError):
    """A recorded settings mapping that cannot be read; the message names the field."""


def _plain(v: Any) -> bool:
    return isinstance(v, (bool, int, float, str)) and not (
        isinstance(v, float) and not math.isfinite(v))


def _same(here: Any, want: Any) -> bool:
    """Whether a solve's value equals a recorded one (10 equals 10.0; a string equals the
    value it spells)."""
    return here == want or ((isinstance(here, str) or isinstance(want, str))
                            and str(here) == str(want))


_MISSING = object()


def _value(problem: Any, key: str) -> Any:
    """The problem's value at the dotted problem-file key (_MISSING: it has no such key)."""
    v: Any = problem
    for part in key.split("."):
        v = getattr(v, part, _MISSING)
        if v is _MISSING:
            return v
    return v


class SolveSettings(Mapping[str, Any]):
    """What the solves of a calibration had: problem-file key -> value, or the sorted list
    of values of solves pooled over several configurations. Read-only; equal to a dict with
    the same items."""

    def __init__(self, values: Mapping[str, Any] | Iterable[tuple[str, Any]] = ()) -> None:
        self._values = dict(values)

    def __getitem__(self, key: str) -> Any:
        return self._values[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def __repr__(self) -> str:
        return f"SolveSettings({self._values!r})"

    @classmethod
    def of(cls, problem: Any, keys: Iterable[str]) -> SolveSettings:
        """The problem's values at ``keys`` (the problem as solved: its profile resolved);
        a number as a float, any other value as its string."""
        out = {}
        for key in keys:
            v = _value(problem, key)
            if v is not _MISSING:
                num = isinstance(v, (int, float)) and not isinstance(v, bool)
                out[key] = float(v) if num else str(v)
        return cls(out)

    @classmethod
    def shared(cls, records: list[Mapping[str, Any]], pool: bool
               ) -> tuple[SolveSettings, list[str]]:
        """What the solves of several records had in common: each key's value where they
        agree; where they differ, the sorted list of their values (``pool``: a level sized on
        all of them holds for each), or nothing (the key is in the second list returned)."""
        keys = list(dict.fromkeys(k for r in records for k in r))
        out: dict[str, Any] = {}
        disagree = []
        for key in keys:
            vals: list[Any] = []
            for r in records:
                if key in r and not any(_same(r[key], v) for v in vals):
                    vals.append(r[key])
            if len(vals) == 1:
                out[key] = vals[0]
            elif pool:
                out[key] = sorted(vals, key=str)
            else:
                disagree.append(key)
        return cls(out), disagree

    def without(self, drop: Mapping[str, Any]) -> SolveSettings:
        """The record without the keys whose value equals ``drop``'s (e.g. the defaults)."""
        return SolveSettings({k: v for k, v in self.items()
                              if not (k in drop and _same(v, drop[k]))})

    def holds_for(self, key: str, value: Any) -> bool:
        """Whether a solve with ``value`` at ``key`` was made as the record's were (a key it
        does not record: yes)."""
        if key not in self:
            return True
        want = self[key]
        return any(_same(value, w) for w in want) if isinstance(want, list) \
            else _same(value, want)

    def differences(self, problem: Any, whose: str = "the level") -> list[str]:
        """Where this problem's solve differs from the recorded ones: one ``KEY: VALUE
        (WHOSE: RECORDED)`` per differing key (a key the problem has not: not compared)."""
        out = []
        for key, want in self.items():
            here = _value(problem, key)
            if here is _MISSING or self.holds_for(key, here):
                continue
            shown = ", ".join(map(str, want)) if isinstance(want, list) else want
            out.append(f"{key}: {here} ({whose}: {shown})")
        return out

    def to_dict(self) -> dict[str, Any]:
        """The profile's mapping (plain values, lists copied)."""
        return {k: list(v) if isinstance(v, list) else v for k, v in self.items()}

    @classmethod
    def read(cls, d: Any, field: str, pooled: bool = False,
             short_keys: bool = False) -> SolveSettings:
        """Check and read a profile's record at ``field`` (None: nothing recorded). Each key is
        under ``estimation.`` (``short_keys``: or given without it, as older profiles wrote
        a level's record), each value a number, a string or a boolean (``pooled``: or a list
        of them). A SettingsError names the field and the key."""
        if d is None:
            return cls()
        if not isinstance(d, dict):
            raise SettingsError(f"'{field}': expected a mapping of estimation keys to "
                                f"values, got {d!r}")
        out = {}
        for k, v in d.items():
            if isinstance(k, str) and short_keys and not k.startswith(PREFIX):
                k = PREFIX + k
            if not isinstance(k, str) or not k.startswith(PREFIX):
                raise SettingsError(f"'{field}': expected keys under '{PREFIX}' (e.g. "
                                    f"{PREFIX}weights.G), got {k!r}")
            ok = _plain(v) or (pooled and isinstance(v, list) and bool(v)
                               and all(map(_plain, v)))
            if not ok:
                raise SettingsError(f"'{field}.{k}': expected a number, a string or a boolean"
                                    + (" (or a list of them)" if pooled else "")
                                    + f", got {v!r}")
            out[k] = list(v) if isinstance(v, list) else v
        return cls(out)


__all__ = ["LEVEL_KEYS", "PREFIX", "SettingsError", "SolveSettings"]
