"""The numbers the documents quote, generated from runs and checked against the documents.

The README, ``proofs/*.md`` and ``lectures/README.md`` quote numbers from runs
of the presets.  None of them is typed by hand: :func:`generate` runs the
presets of :data:`RUNS` and extracts every quoted number into
``proofs/quoted.json`` (committed), and :func:`check_documents` compares the
documents with that file.

Marking, so that a reader on GitHub sees only the number (HTML comments are
not rendered):

* a number is followed immediately by ``<!--q:KEY-->``, e.g.
  ``stays 0.84<!--q:paper-4.2-group.obstacle_clearance_followers--> m clear``;
  the quoted text is the number right before the marker (digits, a minus
  sign, ``.``, exponent) and must equal the data file's ``text`` for KEY;
  ``<!--q:KEY .3g-->`` quotes the value in a format of its own (a Python
  format spec: ``d``, ``.2f``, ``.3g``, ...), ``<!--q:KEY abs-->`` its
  magnitude ("fails by 621" for a margin of -621);
* a number of a closed loop is an ensemble's (:mod:`gfc_verify.quoted_runs`):
  its text is one value when every replica prints the same, else the range
  ``min–max`` with an en dash (``0.83–0.85<!--q:KEY-->``; a format spec or
  ``abs`` applies to both ends), and a verdict word may be quoted the same
  way (``robust<!--q:RUN.g1.collision_safety.robustness-->``,
  ``violated<!--q:RUN.g1.collision_safety.verdict-->``: ``fragile`` when the
  replicas disagree);
* numbers that are not marked must not be results: ``python -m
  gfc_verify.quoted_scan`` lists every number the documents type by hand
  (its rule and the allow-list ``proofs/quoted_allow.toml``);
* a verbatim listing (what ``gfc-verify run`` prints) is a fenced code block
  whose fence line is preceded by ``<!--q:listing NAME-->``; every line of
  the block except ``...`` lines must appear, in order, among the stored
  lines of NAME (so a listing may be abridged, never altered).  Timings
  (``median solve ... ms``, ``wall time ... s``) are not results and are
  compared with the number masked.

Commands::

    python -m gfc_verify.quoted            # documents against proofs/quoted.json (fast)
    python -m gfc_verify.quoted --write    # run the presets, rewrite proofs/quoted.json
    python -m gfc_verify.quoted --write --only paper-4.1   # one run (or "tests") only
    python -m gfc_verify.quoted --check    # run the presets, compare with the committed file
    python -m gfc_verify.quoted --update-docs  # rewrite the documents' numbers from the file
    python -m gfc_verify.quoted --write --only paper-4.1 --cache DIR  # keep each run in DIR

After a change of verdicts, ``--write --update-docs`` is the one command that
regenerates the file and the documents; review the diff (the prose around a
number is not rewritten).

* a generated markdown table is preceded by ``<!--q:table NAME-->`` on the
  line before its header; its lines must equal :data:`TABLES` ``[NAME]``'s
  rendering of its committed records (``variants``: every controller variant
  on every paper preset, :mod:`gfc_verify.variants.table`, records in
  ``proofs/variant_table.json``).

``--write`` and ``--check`` run every ensemble of :data:`RUNS` and ``gfc-verify
table2`` (many minutes of CPU), and ``--write`` the variant table's ensembles
too (``--only variants`` for those alone, more CPU minutes); the fast form
reads no run.  With ``--cache DIR`` each run's numbers (every key, quoted or
not) are kept in DIR and read back instead of re-run: marking a new number of
a run already cached costs nothing.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tomllib
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from gfc_verify.quoted_runs import (
    RANGE_DASH,
    RUNS,
    VERDICT_WORDS,
    Run,
    render,
    run_numbers,
    table2_listing,
)

__all__ = [
    "ROOT",
    "DATA_FILE",
    "DOCUMENTS",
    "RUNS",
    "Quote",
    "Listing",
    "Run",
    "TABLES",
    "generate",
    "quoted_keys",
    "scan",
    "check_documents",
    "update_documents",
    "compare",
    "main",
]

ROOT = Path(__file__).resolve().parents[1]
DATA_FILE = ROOT / "proofs" / "quoted.json"
#: The documents whose quoted numbers are checked (relative to the repository root).
DOCUMENTS = ("README.md", "lectures/README.md", *sorted(
    str(p.relative_to(ROOT)) for p in (ROOT / "proofs").glob("*.md")))

_ONE = r"-?(?:\d[\d,]*(?:\.\d+)?|\.\d+)(?:e[-+]?\d+)?"
#: A quoted text: a number, a range of the replicas (``0.83–0.85``) or a verdict word.
_NUMBER = (rf"(?:{_ONE}(?:{RANGE_DASH}{_ONE})?|(?<![\w])(?:"
           + "|".join(VERDICT_WORDS) + r"))")
_SPEC = r"(?: ([-+]?\.?\d*[dfge]))?"
_QUOTE = re.compile(rf"({_NUMBER})<!--q:([\w.\-]+){_SPEC}( abs)?-->")
_QUOTE_END = re.compile(_QUOTE.pattern + r"\Z")
_MARKER = re.compile(rf"<!--q:([\w.\-]+){_SPEC}(?: abs)?-->")
_LISTING = re.compile(r"<!--q:listing ([\w.\-]+)-->\s*\n```[^\n]*\n(.*?)\n```", re.S)
_TABLE = re.compile(r"<!--q:table ([\w.\-]+)-->[ \t]*\n((?:\|[^\n]*(?:\n|\Z))+)")
_CODE_SPAN = re.compile(r"`[^`\n]+`")
#: Timings in a listing (solve times, wall time): not results, masked when compared.
_TIMINGS = (re.compile(r"(median solve )[\d.]+( ms)"), re.compile(r"(wall time\s+)[\d.]+( s)"))


def _mask(line: str) -> str:
    for r in _TIMINGS:
        line = r.sub(r"\1...\2", line)
    return line


@dataclass(frozen=True, kw_only=True)
class Quote:
    """A marked number in a document: its key, the text quoted, where."""

    key: str
    text: str
    document: str
    line: int
    spec: str | None = None
    magnitude: bool = False


@dataclass(frozen=True, kw_only=True)
class Listing:
    """A marked verbatim listing: the stored listing's name and the block's lines."""

    name: str
    lines: tuple[str, ...]
    document: str
    line: int


def scan(text: str, document: str = "") -> tuple[tuple[Quote, ...], tuple[Listing, ...]]:
    """Every marked number and listing of a document.

    Raises
    ------
    ValueError
        A ``<!--q:KEY-->`` marker not directly after a number (the marker
        would check nothing).
    """
    # inline code shows the convention itself (`0.84<!--q:KEY--> m`): not a quote
    text = _CODE_SPAN.sub(lambda m: " " * len(m.group(0)), text)
    quotes = []
    for m in _MARKER.finditer(text):
        if m.group(1) == "listing":
            continue
        q = _QUOTE_END.search(text[: m.end()], max(0, m.start() - 80))
        if q is None:
            line = text.count("\n", 0, m.start()) + 1
            raise ValueError(f"{document}:{line}: marker {m.group(0)} does not follow a number")
        quotes.append(Quote(key=q.group(2), text=q.group(1), document=document,
                            line=text.count("\n", 0, q.start()) + 1, spec=q.group(3),
                            magnitude=q.group(4) is not None))
    listings = tuple(
        Listing(name=m.group(1), lines=tuple(m.group(2).splitlines()), document=document,
                line=text.count("\n", 0, m.start()) + 1)
        for m in _LISTING.finditer(text))
    n_markers = len(re.findall(r"<!--q:listing [\w.\-]+-->", text))
    if n_markers != len(listings):
        raise ValueError(f"{document}: a listing marker is not followed by a fenced block")
    return tuple(quotes), listings


def _variant_table() -> list[str]:
    from gfc_verify.variants import table

    return table.render(table.load())


def _hunt_table(variant: str) -> Callable[[], list[str]]:
    def render() -> list[str]:
        from gfc_verify.variants import hunts

        return hunts.render(hunts.load(), variant)

    return render


def _sample_table() -> list[str]:
    from gfc_verify.variants import single_agent_sample

    return single_agent_sample.render(single_agent_sample.load())


def _tradeoff_table() -> list[str]:
    from gfc_verify.variants import tradeoff

    return tradeoff.render(tradeoff.load())


#: Generated tables the documents quote: name -> its lines, rendered from committed records.
TABLES: dict[str, Callable[[], list[str]]] = {
    "variants": _variant_table,
    "hunts-separation": _hunt_table("separation"),
    "hunts-exact-vo": _hunt_table("exact-vo"),
    "hunts-terminal-repair": _hunt_table("terminal-repair"),
    "hunts-terminal-lqr": _hunt_table("terminal-lqr"),
    "hunts-follower-repair": _hunt_table("follower-repair"),
    "tradeoff": _tradeoff_table,
    "terminal-lqr-sample": _sample_table,
}


def _tables(text: str) -> list[tuple[str, list[str], int]]:
    """Every marked table of a document: (name, its lines, line number of the marker)."""
    return [(m.group(1), m.group(2).rstrip("\n").split("\n"),
             text.count("\n", 0, m.start()) + 1) for m in _TABLE.finditer(text)]


def _expected(entry: dict, spec: str | None, magnitude: bool) -> str:
    """The text a quote of ``entry`` must show: its own, or its values in ``spec``."""
    if "values" in entry:  # an ensemble's range (gfc_verify.quoted_runs.render)
        if spec is None and not magnitude:
            return entry["text"]
        return render(entry["values"], spec or entry["format"], magnitude)
    text = entry["text"] if spec is None else render([entry["value"]], spec)
    return text.removeprefix("-") if magnitude else text


def _subsequence(block: Sequence[str], stored: Sequence[str]) -> str | None:
    """The first line of ``block`` not found in order in ``stored`` (None: all are)."""
    it = iter(_mask(s) for s in stored)
    for line in block:
        if line.strip() in ("", "..."):
            continue
        want = _mask(line)
        if not any(s == want for s in it):
            return line
    return None


def check_documents(data: dict, root: Path = ROOT,
                    documents: Iterable[str] = DOCUMENTS) -> list[str]:
    """Every mismatch between the documents' quoted numbers and listings and ``data``."""
    problems = []
    numbers, listings = data["numbers"], data["listings"]
    for doc in documents:
        text = (root / doc).read_text(encoding="utf-8")
        try:
            quotes, blocks = scan(text, doc)
        except ValueError as exc:
            problems.append(str(exc))
            continue
        for q in quotes:
            if q.key not in numbers:
                problems.append(f"{doc}:{q.line}: {q.key} is not in {DATA_FILE.name}")
                continue
            want = _expected(numbers[q.key], q.spec, q.magnitude)
            if q.text != want:
                problems.append(f"{doc}:{q.line}: {q.key} quotes {q.text}, the runs give "
                                f"{want} ({numbers[q.key]['source']})")
        for name, lines, at in _tables(text):
            if name not in TABLES:
                problems.append(f"{doc}:{at}: table {name} is not one of {', '.join(TABLES)}")
                continue
            want = TABLES[name]()
            if lines != want:
                bad = next((f"{a.strip()!r}, the records give {b.strip()!r}"
                            for a, b in zip(lines, want, strict=False) if a != b),
                           f"{len(lines)} lines, the records give {len(want)}")
                problems.append(f"{doc}:{at}: table {name}: {bad}")
        for b in blocks:
            if b.name not in listings:
                problems.append(f"{doc}:{b.line}: listing {b.name} is not in {DATA_FILE.name}")
                continue
            bad = _subsequence(b.lines, listings[b.name])
            if bad is not None:
                problems.append(f"{doc}:{b.line}: listing {b.name}: this line is not in the "
                                f"run's output (in order): {bad.strip()}")
    return problems


def _nearest(line: str, stored: Sequence[str], start: int) -> int | None:
    """Index (>= start) of the stored line sharing the longest prefix with ``line``."""
    best, best_n = None, 0
    for i in range(start, len(stored)):
        n = len(_common_prefix(line, stored[i]))
        if n > best_n:
            best, best_n = i, n
    return best if best_n >= _LISTING_KEY else None


def _common_prefix(a: str, b: str) -> str:
    n = 0
    for x, y in zip(a, b, strict=False):
        if x != y:
            break
        n += 1
    return a[:n]


#: Characters a listing line must share with a stored line to be its update
#: (a table row's scope and claim columns, a metric's label).
_LISTING_KEY = 16


def update_documents(data: dict, root: Path = ROOT,
                     documents: Iterable[str] = DOCUMENTS) -> list[str]:
    """Rewrite the quoted numbers and listing lines of the documents from ``data``.

    A marked number is replaced by the data file's text; each line of a
    marked listing by the stored line of the run's output it matches best,
    in order (the longest common prefix, at least a row's scope and claim);
    ``...`` lines and solve times stay.  Returns the documents changed.  Review the diff:
    prose around a number is not rewritten.
    """
    numbers, listings = data["numbers"], data["listings"]
    changed = []
    for doc in documents:
        path = root / doc
        text = path.read_text(encoding="utf-8")

        def number(m: re.Match) -> str:
            if m.group(2) not in numbers:
                return m.group(0)
            want = _expected(numbers[m.group(2)], m.group(3), m.group(4) is not None)
            return want + m.group(0)[len(m.group(1)):]

        def listing(m: re.Match) -> str:
            stored = listings.get(m.group(1))
            if stored is None:
                return m.group(0)
            out, at = [], 0
            for line in m.group(2).splitlines():
                i = None if line.strip() in ("", "...") else _nearest(line, stored, at)
                if i is None:
                    out.append(line)
                else:  # a timing is not a result: the document's stays
                    new = stored[i]
                    for r in _TIMINGS:
                        kept = r.search(line)
                        new = r.sub(kept.group(0), new) if kept else new
                    out.append(new)
                    at = i + 1
            head = m.group(0)[: m.start(2) - m.start(0)]
            return head + "\n".join(out) + "\n```"

        def table(m: re.Match) -> str:
            if m.group(1) not in TABLES:
                return m.group(0)
            tail = "\n" if m.group(2).endswith("\n") else ""
            return m.group(0)[: m.start(2) - m.start(0)] + "\n".join(TABLES[m.group(1)]()) + tail

        new = _TABLE.sub(table, _LISTING.sub(listing, _QUOTE.sub(number, text)))
        if new != text:
            path.write_text(new, encoding="utf-8")
            changed.append(doc)
    return changed


# ------------------------------------------------------------------ the runs
# (the ensembles of the presets and their extractors: gfc_verify.quoted_runs)


def _pinned_counterexamples() -> dict:
    index = tomllib.loads((ROOT / "tests" / "counterexamples" / "index.toml")
                          .read_text(encoding="utf-8"))["counterexample"]
    src = "tests/counterexamples/index.toml (replayed by tests/test_hunt.py)"
    n, cert = len(index), sum(1 for e in index if e.get("certified") is True)
    return {"counterexamples.pinned": {"value": n, "text": str(n), "source": src},
            "counterexamples.certified": {"value": cert, "text": str(cert), "source": src}}


def _grid_sizes() -> dict:
    """The sizes of Table 2's baseline tuning grids (:mod:`gfc_verify.laws.baselines`)."""
    from gfc_verify.laws.baselines import APF_GRID, CONSENSUS_GRID

    src = "gfc_verify/laws/baselines.py (APF_GRID, CONSENSUS_GRID)"
    return {f"table2.{name}_grid": {"value": len(grid), "text": str(len(grid)), "source": src}
            for name, grid in (("apf", APF_GRID), ("consensus", CONSENSUS_GRID))}


def _hostile_cases() -> dict:
    """The cases of the hostile-input corpus ``tests/data/hostile/corpus.toml``."""
    cases = tomllib.loads((ROOT / "tests" / "data" / "hostile" / "corpus.toml")
                          .read_text(encoding="utf-8"))["case"]
    return {"hostile.cases": {"value": len(cases), "text": str(len(cases)),
                              "source": "tests/data/hostile/corpus.toml (tests/test_hostile.py)"}}


def _test_count() -> dict:
    """The fast suite's size, as ``pytest -q`` collects it."""
    proc = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q"], cwd=ROOT,
                          capture_output=True, text=True, check=False)
    m = re.search(r"(\d+)(?:/\d+)? tests? collected", proc.stdout) or re.search(
        r"(\d+) tests? collected", proc.stdout)
    if m is None:
        raise RuntimeError(f"pytest --collect-only gave no count:\n{proc.stdout[-2000:]}")
    n = int(m.group(1))
    return {"tests.fast": {"value": n, "text": str(n), "source": "pytest --collect-only -q"}}


def _mutation_score() -> dict:
    """The curated mutants killed and in all, as ``python -m tests.mutation`` prints them."""
    proc = subprocess.run([sys.executable, "-m", "tests.mutation"], cwd=ROOT,
                          capture_output=True, text=True, check=False)
    m = re.search(r"mutation score: (\d+) / (\d+) killed", proc.stdout)
    if m is None:
        raise RuntimeError(f"python -m tests.mutation gave no score:\n{proc.stdout[-2000:]}"
                           f"{proc.stderr[-2000:]}")
    src = "python -m tests.mutation (tests/mutants/catalogue.toml)"
    return {"mutants.killed": {"value": int(m.group(1)), "text": m.group(1), "source": src},
            "mutants.total": {"value": int(m.group(2)), "text": m.group(2), "source": src}}


def quoted_keys(root: Path = ROOT, documents: Iterable[str] = DOCUMENTS) -> set[str]:
    """Every key the documents quote."""
    return {q.key for doc in documents
            for q in scan((root / doc).read_text(encoding="utf-8"), doc)[0]}


def _table2(cache: Path | None) -> list[str]:
    stored = None if cache is None else cache / "table2.json"
    if stored is not None and stored.exists():
        return json.loads(stored.read_text(encoding="utf-8"))
    lines = table2_listing()
    if stored is not None:
        stored.parent.mkdir(parents=True, exist_ok=True)
        stored.write_text(json.dumps(lines), encoding="utf-8")
    return lines


def generate(runs: Sequence[Run] = RUNS, tests: bool = True,
             keys: set[str] | None = None, previous: dict | None = None,
             table2: bool = True, cache: Path | None = None) -> dict:
    """Run ``runs`` and collect the quoted numbers and listings (the data file's content).

    Each run is an ensemble (:func:`gfc_verify.quoted_runs.run_numbers`) and
    yields every claim's counts, worst margin, verdict and robustness and the
    run's own quantities, as ranges over its replicas; the file keeps those
    of ``keys`` (default: the keys the documents quote), so it holds no
    number nobody quotes.  ``table2`` adds the listing of ``gfc-verify
    table2``.  With ``previous`` (a data file), its entries of the runs not
    re-run are kept; with ``cache`` (a directory), runs stored there are read,
    not re-run.

    Raises
    ------
    KeyError
        A document quotes a key no run produces.
    """
    keys = quoted_keys() if keys is None else keys
    numbers: dict = {}
    listings: dict = {}
    if previous is not None:
        redone = ({r.name for r in runs} | ({"tests", "mutants"} if tests else set())
                  | ({"table2"} if table2 else set()))
        numbers = {k: v for k, v in previous["numbers"].items()  # run names hold dots
                   if not any(k.startswith(f"{name}.") for name in redone)}
        listings = {k: v for k, v in previous["listings"].items() if k not in redone}
    for r in runs:
        n, lines = run_numbers(r, cache)
        numbers.update(n)
        if lines is not None:
            listings[r.name] = lines
    if table2:
        listings["table2"] = _table2(cache)
    numbers.update(_pinned_counterexamples())
    numbers.update(_grid_sizes())
    numbers.update(_hostile_cases())
    if tests:
        numbers.update(_test_count())
        numbers.update(_mutation_score())
    missing = sorted(keys - set(numbers))
    if missing:
        raise KeyError(f"quoted but produced by no run: {', '.join(missing)}")
    numbers = {k: v for k, v in numbers.items() if k in keys}
    return {"generated_by": "python -m gfc_verify.quoted --write",
            "numbers": dict(sorted(numbers.items())), "listings": listings}


def compare(generated: dict, committed: dict) -> list[str]:
    """Differences between a fresh generation and the committed data file."""
    out = []
    a, b = generated["numbers"], committed["numbers"]
    for key in sorted(set(a) | set(b)):
        if key not in b:
            out.append(f"{key}: new ({a[key]['text']}), not in the committed file")
        elif key not in a:
            out.append(f"{key}: in the committed file, no longer generated")
        elif a[key]["text"] != b[key]["text"]:
            out.append(f"{key}: committed {b[key]['text']}, the runs give {a[key]['text']}")
    for name in sorted(set(generated["listings"]) | set(committed["listings"])):
        x = [_mask(s) for s in generated["listings"].get(name, [])]
        y = [_mask(s) for s in committed["listings"].get(name, [])]
        if x != y:
            diff = next((f"{p!r} != {q!r}" for p, q in zip(x, y, strict=False) if p != q),
                        f"{len(x)} lines != {len(y)} lines")
            out.append(f"listing {name}: differs from the committed one: {diff}")
    return out


def _write_variant_table() -> None:
    """Re-run every (preset, variant) ensemble of the variant table, saving as it goes."""
    from gfc_verify.variants import table

    def save(data: dict) -> None:
        table.DATA_FILE.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")

    save(table.generate(on_record=save))
    print(f"wrote {table.DATA_FILE.relative_to(ROOT)}")


def load(path: Path = DATA_FILE) -> dict:
    return json.loads(path.read_text(encoding="utf-8"))


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m gfc_verify.quoted", description=__doc__.split(
        "\n")[0])
    g = p.add_mutually_exclusive_group()
    g.add_argument("--write", action="store_true", help="run the presets, rewrite the data file")
    g.add_argument("--check", action="store_true",
                   help="run the presets, compare with the committed data file")
    p.add_argument("--only", action="append", metavar="RUN", choices=[
                       *(r.name for r in RUNS), "tests", "variants", "table2"],
                   help="with --write: re-run only this run (repeatable; 'tests' is the test "
                   "count and the mutation score, 'variants' the variant table's ensembles, "
                   "'table2' the Table 2 listing), keep the data file's other entries")
    p.add_argument("--cache", type=Path, metavar="DIR",
                   help="with --write or --check: store each run's numbers in DIR and read "
                   "the runs stored there instead of re-running them")
    p.add_argument("--update-docs", action="store_true",
                   help="rewrite the documents' quoted numbers and listings from the data file")
    args = p.parse_args(argv)
    if args.only and not args.write:
        p.error("--only needs --write")
    if args.write or args.check:
        try:
            if args.write and (not args.only or "variants" in args.only):
                _write_variant_table()
            if args.only:
                fresh = generate([r for r in RUNS if r.name in args.only],
                                 "tests" in args.only, previous=load(),
                                 table2="table2" in args.only, cache=args.cache)
            else:
                fresh = generate(cache=args.cache)
        except (KeyError, RuntimeError, ValueError) as exc:  # a document or a run, named
            print(f"python -m gfc_verify.quoted: {exc.args[0]}", file=sys.stderr)
            return 2
        if args.write:
            DATA_FILE.write_text(json.dumps(fresh, indent=1) + "\n", encoding="utf-8")
            print(f"wrote {DATA_FILE.relative_to(ROOT)}: {len(fresh['numbers'])} numbers, "
                  f"{len(fresh['listings'])} listings")
        else:
            diff = compare(fresh, load())
            print("\n".join(diff) or "the committed data file matches the runs")
            if diff:
                return 1
    if args.update_docs:
        for doc in update_documents(load()):
            print(f"updated {doc}")
    problems = check_documents(load())
    print("\n".join(problems) or "every quoted number matches the data file")
    # exit 1: a quoted number differs (the documents' state, not bad input)
    return 1 if problems else 0


if __name__ == "__main__":
    raise SystemExit(main())
