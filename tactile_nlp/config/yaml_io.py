"""Reading problem and sweep YAML files strictly, and the error every bad input raises.

The loader rejects duplicate keys and reads YAML 1.2 floats such as ``1e-8``; files are UTF-8
(a byte-order mark is fine; a binary or Latin-1 file is refused, saying where it stops being
text); a file is read up to MAX_YAML_BYTES and its aliases may not expand it beyond
MAX_YAML_NODES values (an alias bomb is refused at once); every error is a
:class:`ProblemError` whose message names the file, the key path and
what was expected.
"""

from __future__ import annotations

import copy
import functools
import re
from pathlib import Path
from typing import Any

import yaml

from tactile_nlp.base.fileio import NotTextError, TooLargeError, decode_text, read_bounded


class ProblemError(ValueError):
    """Invalid problem file or override; the message names the file, key path and expectation."""

    def __init__(self, source: str, key: str, message: str) -> None:
        self.source = source  # file name (or "<dict>") the problem came from
        self.key = key  # dotted key path of the offending value ("" for file-level errors)
        self.detail = message  # what was wrong / expected
        super().__init__(f"{source}: {key}: {message}" if key else f"{source}: {message}")


def got(v: Any) -> str:
    """A value as an error message quotes it (cut to 60 characters)."""
    s = repr(v)
    return s if len(s) <= 60 else s[:57] + "..."


class _Loader(yaml.SafeLoader):
    """SafeLoader that rejects duplicate keys and reads ``1e-8`` as a float (YAML 1.2)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r}", key_node.start_mark
                )
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


MAX_YAML_BYTES = 8 << 20  # a problem or sweep file (the shipped ones: at most 13 kB)
MAX_YAML_NODES = 1_000_000  # values of a file with its aliases expanded (10,000 vertices: 30,001)


class _Bounded(_Loader):
    """The strict loader, refusing a document that its aliases make larger than
    MAX_YAML_NODES values (an alias bomb: nine lines that expand to 10**9 values), before
    anything is built from it."""

    def compose_document(self) -> Any:
        node = super().compose_document()
        size = _expanded_size(node, {})
        if size > MAX_YAML_NODES:
            raise yaml.composer.ComposerError(
                None, None, f"more than {MAX_YAML_NODES:,} values with its aliases (*name) "
                "expanded: refused (an alias bomb?)", node.start_mark)
        return node


def _expanded_size(node: yaml.Node, memo: dict[int, int]) -> int:
    """Values under ``node`` (itself included) with every alias expanded; ``memo``: by node."""
    key = id(node)
    if key in memo:
        return memo[key]
    memo[key] = MAX_YAML_NODES + 1  # a node that contains itself: refused
    if isinstance(node, yaml.SequenceNode):
        size = 1 + sum(_expanded_size(v, memo) for v in node.value)
    elif isinstance(node, yaml.MappingNode):
        size = 1 + sum(_expanded_size(k, memo) + _expanded_size(v, memo) for k, v in node.value)
    else:
        size = 1
    memo[key] = min(size, MAX_YAML_NODES + 1)
    return memo[key]


MEMO_YAML_BYTES = 64 << 10  # texts up to this size are parsed once per process


@functools.lru_cache(maxsize=32)
def _parsed(text: str) -> Any:
    return yaml.load(text, Loader=_Bounded)  # noqa: S506 - _Bounded is a SafeLoader


def yaml_load(text: str) -> Any:
    """Parse YAML text with the strict loader (raises yaml.YAMLError; a document nested
    too deeply for the parser is one too). A small text parsed before is not parsed again
    (the pure-Python scanner takes about 40 ms for the commented problems/square.yaml, which
    a sweep or a session loads many times); each call gets its own copy of the values."""
    try:
        if len(text) > MEMO_YAML_BYTES:
            return yaml.load(text, Loader=_Bounded)  # noqa: S506 - _Bounded is a SafeLoader
        return copy.deepcopy(_parsed(text))
    except RecursionError:
        raise yaml.YAMLError("nested too deeply") from None


def _yaml_error(source: str, exc: yaml.YAMLError, what: str = "invalid YAML") -> ProblemError:
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or str(exc)
    if mark is not None:
        return ProblemError(source, "", f"line {mark.line + 1}: {what}: {problem}")
    return ProblemError(source, "", f"{what}: {problem}")


def read_yaml_mapping(
    path: str | Path, *, source: str | None = None, key: str = "", what: str = "file"
) -> dict:
    """Read a YAML file whose top level must be a mapping (problem and sweep files).

    Errors are :class:`ProblemError`: an unreadable file is reported under ``source`` and
    ``key`` (default: the file itself) as "cannot read {what}"; bad YAML and a non-mapping
    top level are reported against the file itself.
    """
    path = Path(path)
    file = str(path)
    try:
        text = decode_text(read_bounded(path, MAX_YAML_BYTES, "a YAML file"))
    except OSError as exc:
        where = f"cannot read {what}" if source is None else f"cannot read {what} {file!r}"
        raise ProblemError(
            file if source is None else source, key, f"{where}: {exc.strerror or exc}"
        ) from exc
    except NotTextError as exc:
        raise ProblemError(file, "", f"line {exc.line}: {exc}") from None
    except TooLargeError as exc:
        raise ProblemError(file, "", str(exc)) from None
    try:
        d = yaml_load(text)
    except yaml.YAMLError as exc:
        raise _yaml_error(file, exc) from exc
    if d is None:  # nothing but blank lines and comments ("got None" said nothing)
        raise ProblemError(file, "", f"the {what} is empty (no keys: only blank lines or "
                           "comments); expected a mapping of keys at the top level")
    if not isinstance(d, dict):
        raise ProblemError(file, "", f"expected a mapping at the top level, got {got(d)}")
    return d
