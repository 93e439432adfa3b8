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
  the ``$ ...`` command lines (with their ``\\`` continuation lines) and
  ``# ...`` comments of an untagged block or of an ``sh`` block that shows a
  ``$`` prompt: the rest of such a block is a program's output, scanned like
  prose (an ``sh`` block without a ``$`` line is commands only);
* formulas: LaTeX math ``$...$`` and ``$$...$$`` (a formula's constants);
* HTML comments, link targets ``](...)`` and URLs.

Not a number of its own (the token is a name or a label):

* a number glued to a letter or an underscore (``2R``, ``E15``, ``C2``,
  ``paper-4.1``, ``g8``, ``x_0``, ``3x6``, ``4.1a``), or to ``/`` on both sides;
  but not a number glued to a unit of :data:`UNITS` (``15x``, ``0.67x``,
  ``12ms``, ``5m`` are results), and ``1E-3`` is a number like ``1e-3``;
* an equation label in parentheses with a letter or a prime: ``(22.g)``,
  ``(14.c+)``, ``(X15.b)``, ``(T3.S2)``, ``(32')``; a formula's argument glued to
  its symbol (``z(0)``, ``p_i(1)``, ``J*(0)``); a bare ``(N)`` is a label only
  when ``N`` is one of the paper's equation numbers (1 to :data:`LAST_EQUATION`)
  and the document writes it as a reference: after a formula or at the line's
  start (past ``#``, ``>``, ``*``, ``|``), after a word of :data:`EQUATION_WORDS`
  (``eq. (9)``, ``of (5)``, ``satisfy (14)``: the words the documents use before
  a label, so a new one needs ``eq. (N)`` or the list), after a label's ``-``,
  ``,``, ``;``, ``/``, ``+`` or ``=``, or after a symbol (one letter, or a token
  with a digit or ``_``).  A decimal in parentheses (``(3.5)``, ``(0.079)``) is
  never a label, nor is ``(N)`` after any other word (``failed solves (12)``) or
  after a code span (```eta_nonpositive` (198)``: a claim's count); a label the
  rule misses is an ``[[allow]]`` entry;
* a citation ``[10]``;
* a reference by name: ``Section 4.1``, ``Theorems 1 and 2``, ``Problems 3-4``,
  ``Table 2``, ``UAV 3``, ``group 4``, ``agents 2 and 5``
  (:data:`REFERENCES`; continued by ``and``, ``or``, ``,``, ``-``, ``to`` with an
  integer after an integer, or a number not starting with 0 after a dotted
  one: ``UAV 4, 0.079 m`` and ``Table 2, 0.3`` end the reference at the comma);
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
    "UNITS",
    "LAST_EQUATION",
    "EQUATION_WORDS",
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

#: Unit letters a measured number may carry glued on (``15x``, ``12ms``, ``5m``): the
#: number stays a number.  Any other glued letter makes the token a name (``2R``, ``3x6``).
UNITS = ("x", "ms", "us", "µs", "ns", "s", "min", "h", "m", "mm", "cm", "km", "k", "kB", "MB", "GB",
         "Hz")
#: The paper's equation numbers run (1)-(59); a bare ``(N)`` beyond them is no label.
LAST_EQUATION = 59
#: Words after which a bare ``(N)`` is an equation reference ("eq. (12)", "of (5)",
#: "rows (22)-(28)", "satisfy (14)"); read off the documents' own usage.
EQUATION_WORDS = (
    "eq.", "Eq.", "eqs.", "Eqs.", "equation", "equations", "of", "and", "or", "to", "in",
    "on", "from", "by", "for", "as", "at", "is", "so", "no", "the", "what", "when", "through",
    "because", "plus", "without", "with", "under", "via", "chain", "row", "rows", "model",
    "candidate", "constraint", "constraints", "law", "bound", "envelope", "cost", "plan",
    "satisfy", "satisfies", "meets", "meet", "summed", "dropping", "Dropping", "closing",
    "discretisation", "avoidance", "active", "load", "condition", "inequality", "update",
    "eta", "metric", "ray", "rays", "dynamics", "certifies", "Distances", "appended",
    "announced", "plans", "Substituting", "into", "error", "decrease", "imply", "paper",
    "paper's", "By", "against", "which", "half-planes", "chains", "checks", "using", "but",
    "Splitting", "becomes", "reaches", "composes", "premise", "was", "state", "Without",
    "sizes", "links", "ball", "uses", "term", "consequently", "window", "also", "exchanged",
    "Candidate", "Proof", "outside", "step's", "tubes", "tube", "its", "where", "while",
    "given", "realises", "satisfying", "drops", "meeting", "supported", "fly", "When",
    "them", "effect", "claims", "bounds", "candidate's", "worst",
)

_UNIT = "(?:" + "|".join(sorted(map(re.escape, UNITS), key=len, reverse=True)) + ")"
_NUMBER = re.compile(
    r"(?<![\w.])(?<![\w]-)(-?(?:\d+(?:,\d{3})*(?:\.\d+)?|\.\d+)(?:[eE][-+]?\d+)?"
    r"(?:[–-](?:\d+(?:\.\d+)?|\.\d+)(?:[eE][-+]?\d+)?)?)(?!\.\d)(?=" + _UNIT + r"?(?![\w]))")
#: A reference's numbers: an integer continued by integers (``Theorems 1, 2 and 3``,
#: ``Problems 3-4``), or a dotted number continued by numbers not starting with 0
#: (``Sections 4.1 and 4.2``).  ``UAV 4, 0.079 m`` is the reference ``UAV 4`` and a result.
_SEP = r"\s*(?:,|and|or|-|–|to)\s*"
_REF_TAIL = (r"\s+(?:\d+(?!\d|\.\d)(?:" + _SEP + r"[1-9]\d*(?!\d|\.\d))*"
             r"|\d+(?:\.\d+)+(?:" + _SEP + r"[1-9]\d*(?:\.\d+)*)*)(?!\w)")
_REFERENCE = re.compile(
    r"(?<![\w])(?:" + "|".join(re.escape(w) for w in sorted(REFERENCES, key=len, reverse=True))
    + r")" + _REF_TAIL)
#: An equation label with a letter: ``(22.g)``, ``(14.c+)``, ``(X15.b)``, ``(T3.S2)``.
_LABEL = re.compile(r"\(\s*(?:[A-Z]{1,2}\d+(?:\.[A-Z]?\d+)?(?:\.?[a-z]{1,2})?|\d+\.?[a-z]{1,2})"
                    r"\+?'?\s*\)")
#: A bare ``(N)`` (or ``(N')``): a label by the rule of :func:`_is_label`.
_BARE = re.compile(r"\(\s*(\d+)'?\s*\)")
_BEFORE = re.compile(r"(?:^|(?<=\s))(\S*)\s*$")
_CITATION = re.compile(r"\[\d+(?:\s*,\s*\d+)*\]")
_VERSION = re.compile(r"\b\d+\.\d+\.\d+\b|\b\d{4}-\d{2}-\d{2}\b|\bv\d+(?:\.\d+)*\b")
_SLASHED = re.compile(r"(?<=/)\d+(?=/)")
#: A number inside a formula written in prose: glued to an operator that has an operand
#: on its other side (``k+1``, ``N-1``, ``||x||^2``, ``2*t``), or a relation's 0 or 1.
_FORMULA = re.compile(r"(?<!\d[eE][-+])(?<=[A-Za-z_)\]|][-+*/^])\d+(?:\.\d+)?"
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
    continued = prompted = False  # in a fenced block: a command's "\\" line; a "$" prompt seen
    for i, line in enumerate(lines):
        stripped = line.strip()
        if fence is not None:
            if stripped.startswith("```"):
                fence = None
                out.append("")
            else:
                command = stripped.startswith(("$ ", "# ")) or continued
                continued = command and stripped.endswith("\\")
                code = (fence in _CODE_TAGS and not (fence == "sh" and prompted)) or command
                out.append("" if code else line)
            continue
        if stripped.startswith("```"):
            fence, continued = stripped[3:].strip(), False
            end = next((j for j in range(i + 1, len(lines))
                        if lines[j].strip().startswith("```")), len(lines))
            prompted = any(x.strip().startswith("$ ") for x in lines[i + 1:end])
            out.append("")
            continue
        indented = line.startswith("    ") and (prev_blank or indented) and bool(stripped)
        out.append("" if indented else line)
        prev_blank = not stripped
    return out


def _is_label(line: str, raw: str, m: re.Match) -> bool:
    """Whether the bare ``(N)`` of ``m`` is an equation label by the rule of :data:`_BARE`.

    ``line`` is the masked line, ``raw`` the line as written (same columns).
    """
    if m.start() and (line[m.start() - 1] in "*)]'" or line[m.start() - 1].isalnum()):
        return True  # glued to a symbol: a formula's argument (z(0), p_i(1), J*(0))
    if not 1 <= int(m.group(1)) <= LAST_EQUATION:
        return False
    if raw[:m.start()].rstrip().endswith("`"):
        return False  # after a claim's name: `eta_nonpositive` (198) is a count
    word = _BEFORE.search(line[:m.start()]).group(1).strip("*\"'([|:#>")
    return (not word or word in EQUATION_WORDS or word[-1] in "-–),;/+|`.="
            or re.fullmatch(r"[A-Za-z]|\S*[\d_]\S*", word) is not None)


def numbers(text: str, document: str = "") -> list[Unquoted]:
    """Every number of ``text`` the rule counts as a possible result (before the allow-list)."""
    raw = text.split("\n")
    found = []
    for i, line in enumerate(_masked(text)):
        line = _BARE.sub(lambda m, masked=line, written=raw[i]:
                         _blank(m) if _is_label(masked, written, m) else m.group(0), line)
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
