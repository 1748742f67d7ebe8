"""Safe YAML reading with field paths and line numbers for error messages.

Documents are read from libyaml's C event stream (``yaml.CSafeLoader``'s parser; the
pure-Python one where PyYAML was built without libyaml) and built here, in one pass and
without recursion, with YAML 1.1's safe types (the same results as ``yaml.safe_load``).
While building, the reader refuses:

- a file larger than ``limits.MAX_FILE_BYTES``;
- an alias that refers to a node containing it (``x: &a [*a]``);
- nesting deeper than ``limits.MAX_YAML_DEPTH``;
- more than ``limits.MAX_YAML_NODES`` nodes counted with every alias expanded (a
  "billion laughs" file is refused in milliseconds: aliases share their data, nothing is
  expanded);
- a key given twice in one mapping (``H: 6.4`` then ``H: 0.05``), naming both lines;
- tags beyond the safe ones, and keys that are not scalars.

Beside the data it keeps a light tree of line numbers; a field path's line
(``generators[2].governor.R``) is looked up only when an error is reported.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from yaml.constructor import SafeConstructor
from yaml.resolver import Resolver

from pfscreen import limits
from pfscreen.errors import InputError

_Parser = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
_MERGE = "tag:yaml.org,2002:merge"
_T = "tag:yaml.org,2002:"
_STR, _MAP, _SEQ = _T + "str", _T + "map", _T + "seq"
_SCALAR_TAGS = {_T + n for n in ("str", "int", "float", "bool", "null", "timestamp", "binary")}


class _Lines:
    """Line numbers of one mapping or list: ``line`` of the node, and per key (mapping)
    or index (list) the line of the key or item and its own _Lines (None for scalars)."""
    __slots__ = ("line", "items")

    def __init__(self, line, items):
        self.line, self.items = line, items


@dataclass
class Doc:
    """A parsed YAML document: its data, source text, file name and line numbers."""

    data: Any
    text: str
    file: str
    root: Any = field(default=None, repr=False)       # _Lines of the top node

    def line_of(self, path: str) -> int | None:
        """The line of ``path`` or of its nearest enclosing field (None if unknown)."""
        return _line_of(self.root, path)

    @property
    def lines(self) -> dict[str, int]:
        """Every field path and its line (computed on demand; for inspection)."""
        return _line_map(self.root)

    def error(self, path: str, message: str) -> InputError:
        """An InputError at ``path``, with the line of the nearest enclosing field."""
        return InputError(message, self.file, path or None, self.line_of(path))


def _line_of(root: _Lines | None, path: str) -> int | None:
    if root is None:
        return None
    node, rest, line = root, path, root.line
    while rest and node is not None:
        items = node.items
        if isinstance(items, list):
            if not rest.startswith("["):
                break
            close = rest.find("]")
            try:
                line, node = items[int(rest[1:close])]
            except (ValueError, IndexError):
                break
            rest = rest[close + 1:]
        else:
            best = None
            for key in items:
                if rest == key or rest.startswith(key + ".") or rest.startswith(key + "["):
                    if best is None or len(key) > len(best):
                        best = key
            if best is None:
                break
            line, node = items[best]
            rest = rest[len(best):]
        if rest.startswith("."):
            rest = rest[1:]
    return line


def _line_map(root: _Lines | None) -> dict[str, int]:
    """Path → line for every field; each shared (aliased) part walked once."""
    out: dict[str, int] = {}
    if root is None:
        return out
    out[""] = root.line
    seen: set[int] = set()
    stack = [(root, "")]
    while stack:
        node, path = stack.pop()
        if id(node) in seen:
            continue
        seen.add(id(node))
        its = node.items.items() if isinstance(node.items, dict) else enumerate(node.items)
        for k, (line, sub) in its:
            p = (f"{path}.{k}" if path else str(k)) if isinstance(node.items, dict) else f"{path}[{k}]"
            out[p] = line
            if sub is not None:
                stack.append((sub, p))
    return out


class _MergeKey:
    """The ``<<`` key of a YAML merge."""


_MERGE_KEY = _MergeKey()
_NOKEY = object()


class _Builder:
    """Data from a YAML event stream, iteratively, with the checks of the module doc."""

    def __init__(self, file: str):
        self.file = file
        self.resolver = Resolver()
        self.constructor = SafeConstructor()
        self.tags: dict = {}              # (value, implicit) -> tag, for untagged scalars
        self.values: dict = {}            # (tag, value) -> constructed immutable scalar
        self.anchors: dict = {}           # name -> (data, lines, expanded size, depth); None while open
        self.count = 0                    # nodes so far, aliases expanded

    def fail(self, msg: str, mark, path: str | None = None) -> InputError:
        return InputError(msg, self.file, path, mark.line + 1 if mark is not None else None)

    def scalar(self, ev):
        tag = ev.tag
        if tag is None or tag == "!":
            key = (ev.value, ev.implicit)
            tag = self.tags.get(key)
            if tag is None:
                tag = self.tags[key] = self.resolver.resolve(yaml.ScalarNode, ev.value, ev.implicit)
        if tag == _STR:
            return ev.value
        if tag == _MERGE:
            return _MERGE_KEY
        if tag not in _SCALAR_TAGS:
            raise self.fail(f"unsupported tag {tag!r} (only plain data types are read)", ev.start_mark)
        key = (tag, ev.value)
        v = self.values.get(key, _NOKEY)
        if v is not _NOKEY:
            return v
        node = yaml.ScalarNode(tag, ev.value, ev.start_mark, ev.end_mark, ev.style)
        try:
            v = self.constructor.construct_object(node)
        except (ValueError, OverflowError) as exc:     # an integer of 4300+ digits, a bad timestamp
            raise self.fail(f"value out of range: {str(exc).split(';')[0]}", ev.start_mark) from None
        except yaml.YAMLError as exc:
            raise self.fail(f"malformed YAML: {getattr(exc, 'problem', None) or exc}", ev.start_mark) from None
        self.values[key] = v
        return v

    def add(self, n: int, mark) -> None:
        self.count += n
        if self.count > limits.MAX_YAML_NODES:
            raise self.fail(f"the document expands to more than {limits.MAX_YAML_NODES} nodes through its "
                            "aliases (the limit; a YAML bomb?)", mark)

    def build(self, events):
        """(data, lines) of the single document in ``events`` (None if empty)."""
        SE, AL, SS, MS = yaml.ScalarEvent, yaml.AliasEvent, yaml.SequenceStartEvent, yaml.MappingStartEvent
        SQE, MPE = yaml.SequenceEndEvent, yaml.MappingEndEvent
        max_depth = limits.MAX_YAML_DEPTH
        # a frame: [is_map, data, lines, anchor, count at start, pending key, key line, merges, depth below]
        stack: list[list] = []
        result = None
        docs = 0
        for ev in events:
            t = type(ev)
            if t is SE:
                value = self.scalar(ev)
                self.add(1, ev.start_mark)
                if ev.anchor is not None:
                    self.anchors[ev.anchor] = (value, None, 1, 0)
                result = self._put(stack, value, None, 0, ev.start_mark, result)
            elif t is AL:
                a = self.anchors.get(ev.anchor, _NOKEY)
                if a is _NOKEY:
                    raise self.fail(f"alias *{ev.anchor} names no anchor before it", ev.start_mark)
                if a is None:
                    raise self.fail("an alias refers to a node that contains it (a recursive structure)",
                                    ev.start_mark, self._path(stack))
                value, sub, n, depth = a
                self.add(n, ev.start_mark)
                if len(stack) + depth > max_depth:
                    raise self.fail(f"nesting deeper than {max_depth} levels (the limit)", ev.start_mark)
                result = self._put(stack, value, sub, depth, ev.start_mark, result)
            elif t is MS or t is SS:
                if len(stack) >= max_depth:
                    raise self.fail(f"nesting deeper than {max_depth} levels (the limit)", ev.start_mark)
                is_map = t is MS
                if ev.tag not in (None, "!", _MAP if is_map else _SEQ):
                    raise self.fail(f"unsupported tag {ev.tag!r} (only plain data types are read)", ev.start_mark)
                self.add(1, ev.start_mark)
                if ev.anchor is not None:
                    self.anchors[ev.anchor] = None          # open: an alias to it from inside is a cycle
                stack.append([is_map, {} if is_map else [], _Lines(ev.start_mark.line + 1, {} if is_map else []),
                              ev.anchor, self.count - 1, _NOKEY, 0, None, 0])
            elif t is MPE or t is SQE:
                f = stack.pop()
                data, lines = f[1], f[2]
                if f[7]:
                    data, lines = _merged(data, lines, f[7])
                depth = f[8] + 1
                if f[3] is not None:
                    self.anchors[f[3]] = (data, lines, self.count - f[4], depth)
                result = self._put(stack, data, lines, depth, ev.start_mark, result)
            elif t is yaml.DocumentStartEvent:
                docs += 1
                if docs > 1:
                    raise self.fail("expected a single document in the stream, found another", ev.start_mark)
        return result

    def _put(self, stack, value, sub, depth, mark, result):
        """Place a finished value into the open container (or return it as the document)."""
        if value is _MERGE_KEY and not (stack and stack[-1][0] and stack[-1][5] is _NOKEY):
            # PyYAML has no constructor for a merge tag anywhere but as a mapping key
            raise self.fail("'<<' (a merge key) may only be a mapping key", mark, self._path(stack))
        if not stack:
            return (value, sub)
        f = stack[-1]
        if depth > f[8]:
            f[8] = depth
        line = mark.line + 1
        if not f[0]:
            f[1].append(value)
            f[2].items.append((line, sub))
            return result
        if f[5] is _NOKEY:                       # a key
            if isinstance(value, (list, dict)):
                raise self.fail("a mapping key must be a plain value, not a list or mapping", mark,
                                self._path(stack))
            f[5], f[6] = value, line
            return result
        key, kline = f[5], f[6]
        f[5] = _NOKEY
        if key is _MERGE_KEY:
            ms = [(value, sub)] if isinstance(value, dict) else (
                list(zip(value, [s for _, s in sub.items])) if isinstance(value, list) else [(value, None)])
            if not all(isinstance(m, dict) for m, _ in ms):
                raise self.fail("a merge key (<<) needs a mapping or a list of mappings", mark, self._path(stack))
            f[7] = (f[7] or []) + ms
            return result
        skey = str(key)
        if key in f[1]:
            path = self._path(stack)
            raise self.fail(f"duplicate key {key!r} (first given at line {f[2].items[skey][0]}, again at line "
                            f"{kline})", _Mark(kline), f"{path}.{skey}" if path else skey)
        try:
            f[1][key] = value
        except TypeError:
            raise self.fail("a mapping key must be a plain value", mark, self._path(stack)) from None
        f[2].items[skey] = (kline, sub)
        return result

    @staticmethod
    def _path(stack) -> str:
        """The field path of the value being built (for messages)."""
        out = ""
        parts = []
        for f in stack:
            if f[0]:
                if f[5] is not _NOKEY:
                    parts.append(("k", str(f[5])))
                else:
                    break
            else:
                parts.append(("i", len(f[1])))
        for kind, v in parts:
            out = (f"{out}.{v}" if out else str(v)) if kind == "k" else f"{out}[{v}]"
        return out


class _Mark:
    def __init__(self, line):
        self.line = line - 1


def _merged(data: dict, lines: _Lines, merges):
    """A mapping with merge keys, as PyYAML builds it: the merged keys first, explicit
    keys win, and among merged mappings the first given wins."""
    out: dict = {}
    out_lines: dict = {}
    for m, ml in reversed(merges):
        out.update(m)
        if ml is not None:
            out_lines.update(ml.items)
    out.update(data)
    out_lines.update(lines.items)
    return out, _Lines(lines.line, out_lines)


def _malformed(exc: yaml.YAMLError, file: str) -> InputError:
    mark = getattr(exc, "problem_mark", None)
    line = mark.line + 1 if mark is not None else None
    problem = getattr(exc, "problem", None) or str(exc)
    return InputError(f"malformed YAML: {problem}", file, None, line)


def _read_text(path, file: str) -> str:
    try:
        st = os.stat(path)
        if st.st_size > limits.MAX_FILE_BYTES:
            raise InputError(f"file of {st.st_size} bytes, larger than the limit of {limits.MAX_FILE_BYTES} bytes",
                             file)
        with open(path, "rb") as fh:
            raw = fh.read(limits.MAX_FILE_BYTES + 1)
        if len(raw) > limits.MAX_FILE_BYTES:
            raise InputError(f"larger than the limit of {limits.MAX_FILE_BYTES} bytes", file)
        return raw.decode("utf-8")
    except FileNotFoundError:
        raise InputError("file not found", file) from None
    except IsADirectoryError:
        raise InputError("is a directory, not a file", file) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read file: {exc}", file) from None


def read_yaml(path: str | Path, text: str | None = None) -> Doc:
    """Read a YAML file safely; malformed YAML, a YAML bomb or a duplicate key becomes an
    InputError with its line."""
    file = str(path)
    if text is None:
        text = _read_text(path, file)
    elif len(text) > limits.MAX_FILE_BYTES:
        raise InputError(f"larger than the limit of {limits.MAX_FILE_BYTES} bytes", file)
    parser = _Parser(text)
    try:
        res = _Builder(file).build(_events(parser))
    except yaml.YAMLError as exc:
        raise _malformed(exc, file) from None
    finally:
        parser.dispose()
    if res is None:
        return Doc(None, text, file, None)
    data, lines = res
    return Doc(data, text, file, lines)


def _events(parser):
    get, end = parser.get_event, yaml.StreamEndEvent
    while True:
        ev = get()
        if ev is None or type(ev) is end:
            return
        yield ev


class Fields:
    """Typed access to one YAML mapping with path-aware errors.

    Every getter records the key as known; ``done()`` rejects keys nobody asked for,
    so a typo (``Tdo`` for ``Td0``) is an error rather than a silently used default.
    """

    def __init__(self, doc: Doc, data: Any, path: str):
        self.doc, self.path = doc, path
        if not isinstance(data, dict):
            raise doc.error(path, f"expected a mapping, got {_kind(data)}")
        self.data = data
        self.seen: set[str] = set()

    def sub(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def has(self, key: str) -> bool:
        return key in self.data and self.data[key] is not None

    def raw(self, key: str, default: Any = ..., ) -> Any:
        self.seen.add(key)
        if key not in self.data or self.data[key] is None:
            if default is ...:
                raise self.doc.error(self.sub(key), "missing required field")
            return default
        return self.data[key]

    def num(self, key: str, default: Any = ..., *, positive: bool = False,
            nonneg: bool = False, allow_inf: bool = False) -> float:
        v = self.raw(key, default)
        if v is default and default is not ...:
            return v
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.doc.error(self.sub(key), f"expected a number, got {_kind(v)} {_short(v)}")
        if isinstance(v, int) and abs(v) > limits.MAX_INTEGER:
            raise self.doc.error(self.sub(key), f"number out of range (|x| at most {limits.MAX_INTEGER})")
        v = float(v)
        if v != v:
            raise self.doc.error(self.sub(key), "must not be NaN")
        if v in (float("inf"), float("-inf")):
            if not allow_inf:
                raise self.doc.error(self.sub(key), "must be finite")
        elif abs(v) > limits.MAX_NUMBER:
            raise self.doc.error(self.sub(key), f"number out of range (|x| at most {limits.MAX_NUMBER:g}), got {v:g}")
        if positive and not v > 0:
            raise self.doc.error(self.sub(key), f"must be positive, got {v:g}")
        if nonneg and v < 0:
            raise self.doc.error(self.sub(key), f"must not be negative, got {v:g}")
        return v

    def integer(self, key: str, default: Any = ...) -> int:
        v = self.raw(key, default)
        if v is default and default is not ...:
            return v
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.doc.error(self.sub(key), f"expected an integer, got {_kind(v)} {_short(v)}")
        if abs(v) > limits.MAX_INTEGER:
            raise self.doc.error(self.sub(key), f"integer out of range (|n| at most {limits.MAX_INTEGER})")
        return v

    def string(self, key: str, default: Any = ..., choices: tuple[str, ...] | None = None) -> str:
        v = self.raw(key, default)
        if v is default and default is not ...:
            return v
        if isinstance(v, bool) or not isinstance(v, (str, int, float)):
            raise self.doc.error(self.sub(key), f"expected a string, got {_kind(v)}")
        v = str(v)
        if choices is not None and v not in choices:
            raise self.doc.error(self.sub(key), f"must be one of {', '.join(choices)}; got {v!r}")
        return v

    def items(self, key: str, default: Any = ...) -> list[Any]:
        v = self.raw(key, default)
        if v is default and default is not ...:
            return v
        if not isinstance(v, list):
            raise self.doc.error(self.sub(key), f"expected a list, got {_kind(v)}")
        return v

    def done(self) -> None:
        # "x-" keys are free-form extensions (YAML anchors for shared data, notes).
        extra = [k for k in self.data if k not in self.seen and not str(k).startswith("x-")]
        if extra:
            raise self.doc.error(self.sub(str(extra[0])), "unknown field")


def _short(v: Any) -> str:
    """repr of a value for a message, cut to 60 characters."""
    try:
        r = repr(v)
    except ValueError:          # an integer too long to print
        return "(too long to print)"
    return r if len(r) <= 60 else r[:57] + "..."


def _kind(v: Any) -> str:
    if v is None:
        return "nothing"
    return {dict: "a mapping", list: "a list", str: "a string", bool: "a boolean",
            int: "an integer", float: "a number"}.get(type(v), type(v).__name__)
