"""The one rule for text that lands in generated C: comments, string literals, identifiers.

Free text (a contract's units and meanings, an ONNX file's names and metadata) may hold
anything, and a C compiler reads a comment only after two earlier translation phases: trigraph
replacement (`??/` is a backslash under -std=c99 -trigraphs) and line splicing (backslash-
newline). So the rule keeps only what cannot take part in either: printable ASCII without
the backslash; every other character is spelled `<U+XXXX>`; `??` is broken to `? ?`; the
comment delimiters `*/` and `/*` are broken to `* /` and `/ *`, and text that starts or ends
with `*` or `/` is padded with a space, so no neighbour in a template can complete one. What
is left can change no token outside its comment or string. Identifiers are checked, never
rewritten: a name that is not a plain C identifier is refused.
"""

from __future__ import annotations

import re

_TRIGRAPH_START = re.compile(r"\?(?=\?)")
IDENTIFIER = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,62}\Z")
"""C identifiers we generate from given names: a letter first (no reserved `_X`/`__`), at most
63 characters (C99's significant length for macros and internal names)."""
_DEFINE = re.compile(r"^\s*#\s*define\s+([A-Za-z_][A-Za-z0-9_]*)", re.M)


def _plain(text: str, also_escaped: str = "") -> str:
    out = []
    for ch in str(text):
        if " " <= ch <= "~" and ch != "\\" and ch not in also_escaped:
            out.append(ch)
        else:
            out.append(f"<U+{ord(ch):04X}>")
    return _TRIGRAPH_START.sub("? ", "".join(out))


def c_comment(text: str) -> str:
    """`text` made safe inside /* ... */ (and on one line)."""
    safe = _plain(text)
    while "*/" in safe or "/*" in safe:
        safe = safe.replace("*/", "* /").replace("/*", "/ *")
    if safe[:1] in ("*", "/"):
        safe = " " + safe
    if safe[-1:] in ("*", "/"):
        safe = safe + " "
    return safe


def c_string(text: str) -> str:
    """`text` as a C string literal, quotes included."""
    return f'"{_plain(text, also_escaped=chr(34))}"'


def c_identifier(name: str, what: str) -> str:
    """`name` if it is an identifier we may generate from; else ValueError naming `what`."""
    if not isinstance(name, str) or not IDENTIFIER.match(name):
        raise ValueError(f"{what} {name!r} is not a C identifier (a letter, then up to 62 "
                         "letters, digits or underscores)")
    return name


def check_unique_macros(text: str, what: str) -> str:
    """`text` (a generated header) if no macro in it is defined twice; else ValueError."""
    seen: set[str] = set()
    for name in _DEFINE.findall(text):
        if name in seen:
            raise ValueError(f"{what}: the macro {name} would be defined twice (rename the field "
                             "or prefix it comes from)")
        seen.add(name)
    return text
