"""The HIERARCHY section of a BVH file (see :mod:`.bvh` for the conventions): tokens read line by
line, joints with their OFFSET and CHANNELS, End Sites named after their parent."""
from __future__ import annotations

import numpy as np

from lazyrig.errors import InputError

POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")
END_SITE_PREFIX = "EndSite_"
_CHANNEL_LOOKUP = {c.lower(): c for c in POSITION_CHANNELS + ROTATION_CHANNELS}
MAX_CHANNELS = 6  # 3 position + 3 rotation channels per joint


class Tokens:
    """Whitespace tokens of the hierarchy, read lazily line by line, with 1-based line numbers."""

    def __init__(self, lines: list[str], path: str | None):
        self.lines = lines
        self.path = path
        self.row = 0  # index of the next line to split
        self.buf: list[str] = []
        self.pos = 0

    @property
    def line(self) -> int:
        return max(self.row, 1)

    def next(self, expected: str) -> str:
        while self.pos >= len(self.buf):
            if self.row >= len(self.lines):
                raise InputError(self.path, f"unexpected end of file, expected {expected} (truncated file?)",
                                 max(len(self.lines), 1))
            self.buf = self.lines[self.row].split()
            self.pos = 0
            self.row += 1
        tok = self.buf[self.pos]
        self.pos += 1
        return tok

    def expect(self, keyword: str) -> None:
        tok = self.next(repr(keyword))
        if tok.upper() != keyword.upper():
            raise InputError(self.path, f"expected {keyword!r}, found {tok!r}", self.line)

    def number(self, what: str) -> float:
        tok = self.next(what)
        try:
            value = float(tok)
        except ValueError:
            raise InputError(self.path, f"{what}: {tok!r} is not a number", self.line) from None
        if not np.isfinite(value):
            raise InputError(self.path, f"{what}: {tok!r} is not a finite number", self.line)
        return value

    def rest_of_line_empty(self) -> bool:
        return self.pos >= len(self.buf)

    def words_before_brace(self) -> list[str]:
        """Consume the rest of the current line up to (not including) a final '{'."""
        rest = self.buf[self.pos:]
        if rest and rest[-1] == "{":
            rest = rest[:-1]
        self.pos += len(rest)
        return rest


class Hierarchy:
    """Joints collected while parsing: file order is depth-first, parents first."""

    def __init__(self) -> None:
        self.names: list[str | None] = []
        self.parents: list[int] = []
        self.offsets: list[tuple[float, float, float] | None] = []
        self.channels: list[list[str]] = []
        self.is_end: list[bool] = []
        self.lines: list[int] = []

    def add(self, name: str | None, parent: int, is_end: bool, line: int) -> int:
        self.names.append(name)
        self.parents.append(parent)
        self.offsets.append(None)
        self.channels.append([])
        self.is_end.append(is_end)
        self.lines.append(line)
        return len(self.names) - 1


def is_count(token: str) -> bool:
    """ASCII digits only (str.isdigit also accepts '¹' and other digits int() refuses)."""
    return token.isascii() and token.isdigit()


def warn(warnings: list[str] | None, path: str | None, line: int, message: str) -> None:
    """Append a "FILE:LINE: message" warning when the caller collects them."""
    if warnings is not None:
        warnings.append(f"{path or '<input>'}:{line}: {message}")


def parse_hierarchy(tokens: Tokens, path: str | None, warnings: list[str] | None = None) -> Hierarchy:
    """The HIERARCHY section: one ROOT and its joints and End Sites, up to the closing brace."""
    tokens.expect("HIERARCHY")
    tok = tokens.next("'ROOT'")
    if tok.upper() != "ROOT":
        raise InputError(path, f"expected 'ROOT', found {tok!r}", tokens.line)
    h = Hierarchy()
    seen: dict[str, int] = {}
    stack = [_open_joint(tokens, h, seen, -1, False, path, warnings)]
    while stack:
        current = stack[-1]
        what = "End Site" if h.is_end[current] else f"joint {h.names[current]!r}"
        tok = tokens.next(f"'}}' closing {what}")
        key = tok.upper()
        if key == "OFFSET":
            if h.offsets[current] is not None:
                raise InputError(path, f"second OFFSET in {what}", tokens.line)
            h.offsets[current] = tuple(tokens.number(f"OFFSET of {what}") for _ in range(3))
        elif key == "CHANNELS":
            if h.is_end[current]:
                raise InputError(path, "an End Site cannot have CHANNELS", tokens.line)
            if h.channels[current]:
                raise InputError(path, f"second CHANNELS line in {what}", tokens.line)
            h.channels[current] = _channels(tokens, what, path)
        elif key == "JOINT":
            if h.is_end[current]:
                raise InputError(path, "an End Site cannot have child joints", tokens.line)
            stack.append(_open_joint(tokens, h, seen, current, False, path, warnings))
        elif key == "END":
            if h.is_end[current]:
                raise InputError(path, "an End Site cannot contain another End Site", tokens.line)
            tokens.expect("Site")
            extra = tokens.words_before_brace() if tokens.pos < len(tokens.buf) else None
            if extra:
                warn(warnings, path, tokens.line, f"name {' '.join(extra)!r} after 'End Site' ignored "
                                                   f"(end sites are named {END_SITE_PREFIX}<parent>)")
            stack.append(_open_joint(tokens, h, seen, current, True, path, warnings))
        elif key == "}":
            if h.offsets[current] is None:
                raise InputError(path, f"{what} has no OFFSET", h.lines[current])
            stack.pop()
        elif key == "ROOT":
            raise InputError(path, "more than one ROOT is not supported", tokens.line)
        else:
            raise InputError(path, f"unexpected {tok!r} in {what}", tokens.line)
    return h


def _open_joint(tokens: Tokens, h: Hierarchy, seen: dict[str, int], parent: int, is_end: bool, path: str | None,
                warnings: list[str] | None) -> int:
    """A joint (its name read, words joined with '_') or an End Site, up to its '{'; its index."""
    name = None
    if not is_end:
        words = tokens.words_before_brace() or [tokens.next("a joint name")]
        if "{" in words or "}" in words:
            raise InputError(path, "joint without a name" if words[0] in ("{", "}") else
                             f"unexpected brace in joint name {' '.join(words)!r}", tokens.line)
        name = "_".join(words)
        if len(words) > 1:
            warn(warnings, path, tokens.line, f"joint name {' '.join(words)!r} has spaces; read as {name!r}")
        if name in seen:
            raise InputError(path, f"duplicate joint name {name!r} (first on line {seen[name]})", tokens.line)
        seen[name] = tokens.line
    j = h.add(name, parent, is_end, tokens.line)
    tokens.expect("{")
    return j


def _channels(tokens: Tokens, what: str, path: str | None) -> list[str]:
    """A CHANNELS line after its keyword: the count, then that many distinct known channel names."""
    count_tok = tokens.next("the channel count")
    line = tokens.line
    if not is_count(count_tok) or not 0 <= int(count_tok) <= MAX_CHANNELS:
        raise InputError(path, f"channel count {count_tok!r} must be an integer from 0 to {MAX_CHANNELS}", line)
    names: list[str] = []
    for _ in range(int(count_tok)):
        ch = tokens.next("a channel name")
        canon = _CHANNEL_LOOKUP.get(ch.lower())
        if canon is None:
            raise InputError(path, f"unknown channel {ch!r} in {what} (CHANNELS {count_tok} "
                                   "lists fewer names than its count?)", tokens.line)
        if canon in names:
            raise InputError(path, f"channel {canon} listed twice in {what}", tokens.line)
        names.append(canon)
    return names


def end_site_names(h: Hierarchy) -> list[str]:
    """Apply the String_E + String_Parent naming to end sites (see module docstring)."""
    taken = {n for n in h.names if n is not None}
    names: list[str] = []
    for j, name in enumerate(h.names):
        if name is None:
            base = END_SITE_PREFIX + str(h.names[h.parents[j]])
            candidate, k = base, 2
            while candidate in taken:
                candidate, k = f"{base}_{k}", k + 1
            taken.add(candidate)
            name = candidate
        names.append(name)
    return names
