"""Numbers typed by hand: every result number a document shows must be generated.

:mod:`gfc_verify.quoted` checks the numbers the documents *mark*
(``<!--q:KEY-->``, listings, tables).  This module finds the ones nobody
marked: it walks the documents of :data:`gfc_verify.quoted.DOCUMENTS` and
lists every number that is neither generated nor, by the rule below, a
number that no run or computation produced.

The rule (what is *not* a result)
---------------------------------
Not scanned at all:

* what :mod:`gfc_verify.quoted` checks: marked numbers, marked listings and
  marked tables;
* code: inline code spans, fenced blocks tagged with a language (``sh``,
  ``toml``, ``python``: commands and files, whose numbers are arguments),
  indented code blocks (four spaces after a blank line: derivations), and
  the ``$ ...`` command lines of an untagged block (the rest of an untagged
  block is a program's output, scanned like prose);
* formulas: LaTeX math ``$...$`` and ``$$...$$`` (a formula's constants);
* HTML comments, link targets ``](...)`` and URLs.

Not a number of its own (the token is a name or a label):

* a number glued to a letter or an underscore (``2R``, ``E15``, ``C2``,
  ``paper-4.1``, ``g8``, ``x_0``, ``3x6``), or to ``/`` on both sides;
* an equation label in parentheses: ``(9)``, ``(22.g)``, ``(14.c+)``, ``(X15.b)``;
* a citation ``[10]``;
* a reference by name: ``Section 4.1``, ``Theorems 1 and 2``, ``Problems 3-4``,
  ``Table 2``, ``UAV 3``, ``group 4``, ``agents 2 and 5``, ``issue 9``
  (:data:`REFERENCES`; continued by ``and``, ``or``, ``,``, ``-``, ``to``);
* a formula in prose: a number glued to an operator with an operand on its
  other side (``k+1``, ``N-1``, ``||x||^2``, ``2*t``), and a 0 or 1 right
  after a relation (``eta > 0``, ``k = 0``, ``||n|| = 1``: an inequality's
  bound, an initial step; a result 0 or 1 written as ``= 1`` escapes the
  scan, so quote counts as ``1 of 5`` or mark them);
* versions and dates: ``Python 3.11``, ``1.2.3``, ``2026-12-24``;
* the number of an ordered-list item or heading at the start of a line.

Everything else is a result unless the allow-list :data:`ALLOW_FILE` names it:
an entry gives the document (or ``*``), a ``context`` that must occur on
the line and contain the number, and the reason (the paper's own parameter
quoted as the paper's, a scenario default, a count of things named in the
text, ...).  An entry that matches nothing is stale and reported, so the
list cannot outgrow the documents.

A number that is a result and cannot yet be regenerated at reasonable cost
is also an entry, in the ``[[pending]]`` table of the same file, with its
reason: :func:`unquoted` reports it apart, so the count of hand-typed result
numbers is visible (``python -m gfc_verify.quoted_scan``) and can only shrink
(``tests/test_quoted_scan.py``).
"""

from __future__ import annotations

import argparse
import re
import tomllib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

__all__ = [
    "ALLOW_FILE",
    "REFERENCES",
    "Unquoted",
    "Allow",
    "numbers",
    "load_allow",
    "unquoted",
    "main",
]

ALLOW_FILE = Path(__file__).resolve().parents[1] / "proofs" / "quoted_allow.toml"

#: Words after which a number names something (a section, an agent, ...), not a quantity.
REFERENCES = (
    "Section", "Sections", "Sec.", "§", "Theorem", "Theorems", "Lemma", "Lemmas", "Assumption",
    "Assumptions", "Remark", "Remarks", "Table", "Tables", "Fig.", "Figs.", "Figure",
    "Figures", "Algorithm", "Algorithms", "Problem", "Problems", "Definition", "Corollary",
    "Proposition", "Property", "Example", "Step", "step F", "Lecture", "Lectures", "lecture",
    "lectures", "Chapter", "Part", "issue", "issues", "eq.", "Eq.", "eqs.", "Eqs.",
    "equation", "equations", "UAV", "UAVs", "agent", "agents", "Agent", "group", "groups",
    "Group", "Groups", "leader", "follower", "followers", "obstacle", "obstacles", "Obstacle",
    "replica", "replicas", "Replica", "item", "items", "wave", "Wave", "member", "layer",
    "stage", "Case", "case", "Python", "row", "pair", "pairs", "Appendix", "Stage",
)

_NUMBER = re.compile(
    r"(?<![\w.])(?<![\w]-)(-?(?:\d+(?:,\d{3})*(?:\.\d+)?|\.\d+)(?:e[-+]?\d+)?"
    r"(?:[–-](?:\d+(?:\.\d+)?|\.\d+)(?:e[-+]?\d+)?)?)(?![\w])")
_REF_TAIL = r"\s+\d+(?:\.\d+)*(?:\s*(?:,|and|or|-|–|to)\s*\d+(?:\.\d+)*)*"
_REFERENCE = re.compile(
    r"(?<![\w])(?:" + "|".join(re.escape(w) for w in sorted(REFERENCES, key=len, reverse=True))
    + r")" + _REF_TAIL)
_LABEL = re.compile(r"\(\s*[A-Z]{0,2}\d+(?:\.\d+)?(?:\.?[a-z]{1,2})?\+?\s*\)")
_CITATION = re.compile(r"\[\d+(?:\s*,\s*\d+)*\]")
_VERSION = re.compile(r"\b\d+\.\d+\.\d+\b|\b\d{4}-\d{2}-\d{2}\b|\bv\d+(?:\.\d+)*\b")
_SLASHED = re.compile(r"(?<=/)\d+(?=/)")
#: A number inside a formula written in prose: glued to an operator that has an operand
#: on its other side (``k+1``, ``N-1``, ``||x||^2``, ``2*t``), or a relation's 0 or 1.
_FORMULA = re.compile(r"(?<!\de[-+])(?<=[A-Za-z_)\]|][-+*/^])\d+(?:\.\d+)?"
                      r"|\d+(?:\.\d+)?(?=[-+*/^][A-Za-z_(|])"
                      r"|(?<=[<>=≤≥] )[01](?!\.\d|\d)|(?<=[<>=≤≥])[01](?!\.\d|\d)")
_LEAD = re.compile(r"^\s*(?:#+\s+)?(?:\d+(?:\.\d+)*[.)]\s)")
_INLINE = (re.compile(r"`[^`\n]+`"), re.compile(r"\$\$.*?\$\$", re.S),
           re.compile(r"\$[^$\n]+\$"), re.compile(r"<!--.*?-->", re.S),
           re.compile(r"\]\([^)\s]*\)"), re.compile(r"https?://\S+"))
_CODE_TAGS = ("sh", "toml", "python")


@dataclass(frozen=True, kw_only=True)
class Unquoted:
    """A number in a document that no marker generates."""

    document: str
    line: int
    number: str
    text: str  # the line, as written
    column: int  # where the number starts on the line (0-based)


@dataclass(frozen=True, kw_only=True)
class Allow:
    """An allow-list entry: ``number`` inside ``context`` on a line of ``document``."""

    document: str
    number: str
    context: str
    reason: str
    kind: Literal["allow", "pending"]


def _blank(m: re.Match) -> str:
    return re.sub(r"[^\n]", " ", m.group(0))


def _masked(text: str) -> list[str]:
    """The document's lines with every region the rule does not scan blanked out."""
    import gfc_verify.quoted as quoted

    text = quoted._QUOTE.sub(_blank, text)
    text = quoted._TABLE.sub(_blank, text)
    text = quoted._LISTING.sub(_blank, text)
    for r in _INLINE:
        text = r.sub(_blank, text)
    lines = text.split("\n")
    out, fence, prev_blank, indented = [], None, True, False
    for line in lines:
        stripped = line.strip()
        if fence is not None:
            if stripped.startswith("```"):
                fence = None
                out.append("")
            else:
                code = fence in _CODE_TAGS or stripped.startswith("$ ")
                out.append("" if code else line)
            continue
        if stripped.startswith("```"):
            fence = stripped[3:].strip()
            out.append("")
            continue
        indented = line.startswith("    ") and (prev_blank or indented) and bool(stripped)
        out.append("" if indented else line)
        prev_blank = not stripped
    return out


def numbers(text: str, document: str = "") -> list[Unquoted]:
    """Every number of ``text`` the rule counts as a possible result (before the allow-list)."""
    raw = text.split("\n")
    found = []
    for i, line in enumerate(_masked(text)):
        for r in (_REFERENCE, _LABEL, _CITATION, _VERSION, _SLASHED, _FORMULA, _LEAD):
            line = r.sub(_blank, line)
        for m in _NUMBER.finditer(line):
            found.append(Unquoted(document=document, line=i + 1, number=m.group(1),
                                  text=raw[i], column=m.start(1)))
    return found


def load_allow(path: Path = ALLOW_FILE) -> list[Allow]:
    """The allow-list's entries (``[[allow]]``: not results; ``[[pending]]``: typed results).

    Raises
    ------
    ValueError
        An entry without ``document``, ``number``, ``context`` or ``reason``, or
        whose context does not contain its number.
    """
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    out = []
    for kind in ("allow", "pending"):
        for i, e in enumerate(data.get(kind, [])):
            missing = [f for f in ("document", "number", "context", "reason") if not e.get(f)]
            if missing:
                raise ValueError(f"{path.name}: {kind}[{i}] lacks {', '.join(missing)}")
            if str(e["number"]) not in e["context"]:
                raise ValueError(f"{path.name}: {kind}[{i}]: context {e['context']!r} does not "
                                 f"contain {e['number']!r}")
            out.append(Allow(document=e["document"], number=str(e["number"]),
                             context=e["context"], reason=e["reason"], kind=kind))
    return out


def _allows(entry: Allow, u: Unquoted) -> bool:
    if entry.document not in ("*", u.document) or entry.number != u.number:
        return False
    start = 0
    while (at := u.text.find(entry.context, start)) >= 0:
        for m in re.finditer(re.escape(entry.number), entry.context):
            if at + m.start() == u.column:
                return True
        start = at + 1
    return False


def unquoted(root: Path | None = None, documents: Iterable[str] | None = None,
             allow: Sequence[Allow] | None = None
             ) -> tuple[list[Unquoted], list[tuple[Unquoted, Allow]], list[Allow]]:
    """The documents' result numbers that are neither generated nor allowed.

    Returns ``(typed, pending, stale)``: numbers no rule or entry explains,
    numbers a ``[[pending]]`` entry names (results still typed by hand), and
    the entries that matched nothing.
    """
    import gfc_verify.quoted as quoted

    root = quoted.ROOT if root is None else root
    documents = quoted.DOCUMENTS if documents is None else documents
    allow = load_allow() if allow is None else allow
    used: set[int] = set()
    typed, pending = [], []
    for doc in documents:
        for u in numbers((root / doc).read_text(encoding="utf-8"), doc):
            hits = [j for j, e in enumerate(allow) if _allows(e, u)]
            if not hits:
                typed.append(u)
                continue
            used.update(hits)
            if allow[hits[0]].kind == "pending":
                pending.append((u, allow[hits[0]]))
    scanned = set(documents)
    stale = [e for j, e in enumerate(allow) if j not in used
             and (e.document == "*" or e.document in scanned)]
    return typed, pending, stale


def _pending_entry(u: Unquoted, reason: str) -> str:
    """A ``[[pending]]`` entry for ``u``: its number with up to 16 characters either side."""
    a, b = max(0, u.column - 16), min(len(u.text), u.column + len(u.number) + 16)
    context = u.text[a:b].strip()

    def q(x: str) -> str:
        return '"' + x.replace("\\", "\\\\").replace('"', '\\"') + '"'

    return (f"[[pending]]\ndocument = {q(u.document)}\nnumber = {q(u.number)}\n"
            f"context = {q(context)}\nreason = {q(reason)}\n")


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m gfc_verify.quoted_scan",
                                description=__doc__.split("\n")[0])
    p.add_argument("--pending", action="store_true",
                   help="also list the results the allow-list names as still typed by hand")
    p.add_argument("--count", action="store_true", help="print the counts per document only")
    p.add_argument("--pending-toml", metavar="REASON",
                   help="print a [[pending]] entry with REASON for every number typed by hand "
                   "(to review and append to the allow-list; the test's ceiling still holds)")
    args = p.parse_args(argv)
    typed, pending, stale = unquoted()
    if args.pending_toml:
        for u in typed:
            print(_pending_entry(u, args.pending_toml))
        return 0
    if args.count:
        per: dict[str, list[int]] = {}
        for u in typed:
            per.setdefault(u.document, [0, 0])[0] += 1
        for u, _ in pending:
            per.setdefault(u.document, [0, 0])[1] += 1
        for doc, (t, q) in sorted(per.items()):
            print(f"{doc}: {t} typed, {q} pending")
    else:
        for u in typed:
            print(f"{u.document}:{u.line}: {u.number} is typed by hand: {u.text.strip()[:120]}")
        if args.pending:
            for u, e in pending:
                print(f"{u.document}:{u.line}: {u.number} pending ({e.reason})")
    for e in stale:
        print(f"{ALLOW_FILE.name}: stale {e.kind} entry {e.document}: {e.number} in "
              f"{e.context!r}")
    print(f"{len(typed)} typed by hand, {len(pending)} pending, {len(stale)} stale entries")
    return 1 if typed or stale else 0


if __name__ == "__main__":
    raise SystemExit(main())
