"""Carry a TOML file's comments over to another rendering of the same scenario.

``gfc-verify scenarios export`` writes a preset through
:func:`gfc_verify.scenario.export_toml` (every field, in the canonical
layout), which drops the comments citing the paper that the shipped presets
carry.  :func:`merge_comments` puts each comment block back before the line it
annotated: the same table header (the n-th ``[[agents]]`` for the n-th) or the
same key within the same table.  A block whose line the export does not have
is kept at the end of its table, so no comment is lost.
"""

from __future__ import annotations

import re

__all__ = ["merge_comments"]

_HEADER = re.compile(r"^\s*(\[\[?)\s*([A-Za-z0-9_.-]+)\s*\]\]?\s*(#.*)?$")
_KEY = re.compile(r"^\s*([A-Za-z0-9_.-]+|\"[^\"]*\")\s*=")


def _anchors(lines: list[str]) -> list[tuple[str, ...] | None]:
    """Per line: the (table, occurrence, key) it sits at, or None for comments, blanks, values.

    A header's key is ``""``.  Continuation lines of a multi-line array (``[1, 2],``)
    match neither pattern, so they anchor nothing.
    """
    out: list[tuple[str, ...] | None] = []
    table, seen = ("",), {}
    for line in lines:
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            out.append(None)
        elif (m := _HEADER.match(line)) is not None:
            name = m.group(2)
            seen[name] = seen.get(name, 0) + 1
            table = (name, str(seen[name]))
            out.append((*table, ""))
        elif (m := _KEY.match(line)) is not None:
            out.append((*table, m.group(1)))
        else:
            out.append(None)
    return out


def _blocks(lines: list[str]) -> list[tuple[list[str], tuple[str, ...] | None, tuple[str, ...]]]:
    """Comment blocks: (their lines, the anchor of the next line, the table they sit in)."""
    anchors = _anchors(lines)
    blocks = []
    table: tuple[str, ...] = ("",)
    j = 0
    while j < len(lines):
        a = anchors[j]
        if a is not None and a[-1] == "":
            table = a[:-1]
        if lines[j].strip().startswith("#"):
            k = j
            while k < len(lines) and lines[k].strip().startswith("#"):
                k += 1
            nxt = next((anchors[q] for q in range(k, len(lines)) if lines[q].strip()), None)
            blocks.append((lines[j:k], nxt, table))
            j = k
            continue
        j += 1
    return blocks


def merge_comments(commented: str, plain: str) -> str:
    """``plain`` with the comment blocks of ``commented`` inserted where they belong.

    Parameters
    ----------
    commented : str
        The annotated TOML (a shipped preset).
    plain : str
        The same scenario as :func:`~gfc_verify.scenario.export_toml` writes it.

    Returns
    -------
    str
        ``plain`` with every comment block of ``commented`` before the header or
        key it preceded there (or at the end of its table).  The values are
        ``plain``'s.
    """
    src = commented.splitlines()
    dst = plain.splitlines()
    anchors = _anchors(dst)
    index = {a: q for q, a in enumerate(anchors) if a is not None}
    before: dict[int, list[str]] = {}
    table_end: dict[tuple[str, ...], int] = {}
    table: tuple[str, ...] = ("",)
    for q, a in enumerate(anchors):
        if a is not None and a[-1] == "":
            table = a[:-1]
        if dst[q].strip():
            table_end[table] = q + 1
    after: dict[int, list[str]] = {}
    for block, nxt, tbl in _blocks(src):
        if nxt is not None and nxt in index:
            before.setdefault(index[nxt], []).extend(block)
        else:
            after.setdefault(table_end.get(tbl, len(dst)), []).extend(block)
    out: list[str] = []
    for q, line in enumerate(dst):
        out.extend(after.get(q, []))
        out.extend(before.get(q, []))
        out.append(line)
    out.extend(after.get(len(dst), []))
    return "\n".join(out) + "\n"
