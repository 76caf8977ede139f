"""The classic .mdl text format: nested ``Name { key value ... }`` sections.

A value is a quoted string (C-style escapes; a long one is split into several quoted chunks
on consecutive lines, which are one value), a ``[ ... ]`` list, or a bare word to the end of
the line. Read iteratively, so a deeply nested file cannot exhaust the stack.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field


class MdlSyntaxError(ValueError):
    """The text is not in the .mdl grammar; the message gives the line."""


@dataclass
class Section:
    name: str
    values: dict = field(default_factory=dict)
    children: list = field(default_factory=list)


_SPACE = re.compile(r"(?:\s+|#[^\n]*)+")
_NAME = re.compile(r"[A-Za-z_$][\w.$]*")
_QUOTED = re.compile(r'"((?:[^"\\\n]|\\.)*)"')
_BARE = re.compile(r"[^\n]*")
_ESCAPES = {"n": "\n", "t": "\t", "r": "\r", '"': '"', "\\": "\\"}


def unescape(text: str) -> str:
    return re.sub(r"\\(.)", lambda m: _ESCAPES.get(m.group(1), m.group(0)), text)


def escape(text: str) -> str:
    """A string as a quoted .mdl value (the inverse of reading one)."""
    inverse = {v: "\\" + k for k, v in _ESCAPES.items()}
    return '"' + "".join(inverse.get(c, c) for c in text) + '"'


def _line(text: str, at: int) -> int:
    return text.count("\n", 0, at) + 1


def _skip(text: str, at: int) -> int:
    m = _SPACE.match(text, at)
    return m.end() if m else at


def _quoted(text: str, at: int) -> tuple:
    chunks = []
    while at < len(text) and text[at] == '"':
        m = _QUOTED.match(text, at)
        if not m:
            raise MdlSyntaxError(f"line {_line(text, at)}: a string is never closed")
        chunks.append(unescape(m.group(1)))
        after = _skip(text, m.end())
        at = after if after < len(text) and text[after] == '"' else m.end()
    return "".join(chunks), at


def _value(text: str, at: int) -> tuple:
    if text[at] == '"':
        return _quoted(text, at)
    if text[at] == "[":
        end = text.find("]", at)
        if end < 0:
            raise MdlSyntaxError(f"line {_line(text, at)}: a '[' is never closed")
        return text[at:end + 1], end + 1
    m = _BARE.match(text, at)
    return m.group().strip(), m.end()


def parse(text: str) -> Section:
    """The file as a root Section whose children are its top-level sections."""
    root = Section("")
    stack = [root]
    at = _skip(text, 0)
    while at < len(text):
        if text[at] == "}":
            if len(stack) == 1:
                raise MdlSyntaxError(f"line {_line(text, at)}: '}}' without a section to close")
            stack.pop()
            at = _skip(text, at + 1)
            continue
        m = _NAME.match(text, at)
        if not m:
            raise MdlSyntaxError(f"line {_line(text, at)}: expected a name, found "
                                 f"{text[at:at + 20]!r}")
        name, at = m.group(), m.end()
        while at < len(text) and text[at] in " \t":
            at += 1
        if at < len(text) and text[at] == "{":
            child = Section(name)
            stack[-1].children.append(child)
            stack.append(child)
            at += 1
        elif at >= len(text) or text[at] in "\r\n}":
            stack[-1].values[name] = ""
        else:
            stack[-1].values[name], at = _value(text, at)
        at = _skip(text, at)
    if len(stack) > 1:
        raise MdlSyntaxError(f"the section '{stack[-1].name}' is never closed (truncated file?)")
    return root
