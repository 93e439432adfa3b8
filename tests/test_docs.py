"""The documentation site (docs/): built as CI builds it, read as a visitor offline would.

Both editions are built once per session with ``-W --keep-going`` (every
warning an error): the full site and the student edition (``-t student``).
``sphinx-build -b linkcheck`` needs the network, so the internal links are
checked here instead: every href/src of every built page resolves to a file
of the build and every fragment to an id in it.  A page with mathematics is
opened in headless Chromium with the network switched off, and MathJax must
have typeset it.
"""

from __future__ import annotations

import html.parser
import re
import shutil
import sys
import urllib.parse
from pathlib import Path

import pytest

from tests import background
from tests.browser import Chromium, find_chromium

REPO = Path(__file__).resolve().parent.parent
DOCS = REPO / "docs"
sys.path.insert(0, str(DOCS / "_ext"))

import gfc_docs  # noqa: E402  (docs/_ext, the site's Sphinx glue)

# CPU seconds one edition may take before the full build must move to -m slow
# (the task's budget for a CI build; measured about 15 s on this 2-core machine)
BUILD_CPU_BUDGET_S = 90.0


# --- building ----------------------------------------------------------------------------


def _build(out: Path, *extra: str) -> background.Child:
    """One sphinx-build run, with the CPU seconds (user + system) of its own process."""
    return background.run_child(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
         "-d", str(out / ".doctrees"), *extra, str(DOCS), str(out / "html")],
        cwd=REPO, env=background.environment(PYTHONPATH=str(REPO)))


def _built(proc: background.Child, what: str) -> None:
    assert proc.returncode == 0, (
        f"sphinx-build ({what}) failed with -W --keep-going:\n{proc.stdout[-4000:]}\n"
        f"{proc.stderr[-8000:]}")


@background.job("site", "student_site")
def _site_builds(out: Path) -> tuple[background.Child, background.Child, Path]:
    """Both editions, one after the other (both write docs/api/generated); started when
    collection ends, beside the other tests (tests/background.py)."""
    full = _build(out / "full")
    student = _build(out / "student", "-t", "student")
    return full, student, out


@pytest.fixture(scope="session")
def site():
    """The full site, built once: (html directory, CPU seconds)."""
    full, _, out = background.result(_site_builds)
    _built(full, "full site")
    return out / "full" / "html", full.cpu


@pytest.fixture(scope="session")
def student_site(site):
    """The student edition (built after the full site)."""
    _, student, out = background.result(_site_builds)
    _built(student, "student edition")
    return out / "student" / "html", student.cpu


def test_the_site_builds_without_warnings_within_the_ci_budget(site, student_site):
    for (root, cpu), name in ((site, "full site"), (student_site, "student edition")):
        assert (root / "index.html").is_file()
        assert cpu < BUILD_CPU_BUDGET_S, (
            f"the {name} took {cpu:.0f} s of CPU, over the CI budget of "
            f"{BUILD_CPU_BUDGET_S:.0f} s: mark the full build slow and keep a subset in CI")
    print(f"docs build CPU: full {site[1]:.1f} s, student {student_site[1]:.1f} s")


# --- what the built HTML refers to -------------------------------------------------------


class _Refs(html.parser.HTMLParser):
    """The ids, references and text of one HTML page."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.ids: set[str] = set()
        self.refs: list[tuple[str, str, str]] = []  # (tag, attribute, value)
        self.text: list[str] = []
        self._skip = 0

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        for key in ("id", "name") if tag == "a" else ("id",):
            if a.get(key):
                self.ids.add(a[key])
        for key in ("href", "src"):
            if a.get(key) is not None:
                self.refs.append((tag, key, a[key]))
        if tag in ("script", "style"):
            self._skip += 1

    def handle_endtag(self, tag):
        if tag in ("script", "style") and self._skip:
            self._skip -= 1

    def handle_data(self, data):
        if not self._skip:
            self.text.append(data)


def _parse(page: Path) -> _Refs:
    p = _Refs()
    p.feed(page.read_text(encoding="utf-8"))
    return p


def _text(page: Path) -> str:
    """The visible text of a page, whitespace collapsed."""
    return " ".join("".join(_parse(page).text).split())


_EXTERNAL = re.compile(r"^(?:[a-z][a-z0-9+.-]*:|//)", re.I)
# tags whose reference a browser fetches as the page loads (an <a> is only followed)
_FETCHED = {"script", "link", "img", "iframe", "source", "video", "audio", "embed"}


def link_problems(root: Path) -> list[str]:
    """Every broken internal reference and every network fetch of a built site.

    Parameters
    ----------
    root : Path
        The html output directory.

    Returns
    -------
    list of str
        One line per problem: a relative href/src whose file is not in the
        build, a fragment with no such id in its target page, or a script,
        style, image or frame loaded from the network.
    """
    # _static/ holds assets, among them the theme's Jinja macros (webpack-macros.html)
    pages = {p: _parse(p) for p in sorted(root.rglob("*.html"))
             if p.relative_to(root).parts[0] != "_static"}
    problems = []
    for page, refs in pages.items():
        name = page.relative_to(root)
        for tag, attr, value in refs.refs:
            if _EXTERNAL.match(value):
                if tag in _FETCHED and re.match(r"^(?:https?:)?//", value, re.I):
                    problems.append(f"{name}: <{tag} {attr}> loads {value} from the network")
                continue
            parsed = urllib.parse.urlsplit(value)
            path = urllib.parse.unquote(parsed.path)
            target = page if not path else (page.parent / path).resolve()
            if target.is_dir():
                target = target / "index.html"
            if not target.is_file():
                problems.append(f"{name}: <{tag} {attr}={value!r}>: no file {path!r}")
                continue
            frag = urllib.parse.unquote(parsed.fragment)
            if frag and target in pages and frag not in pages[target].ids:
                problems.append(f"{name}: <{tag} {attr}={value!r}>: no id {frag!r} in "
                                f"{target.relative_to(root)}")
    for css in sorted(root.rglob("*.css")):
        if re.search(r"(?:url\(\s*[\"']?|@import\s+[\"']?)(?:https?:)?//",
                     css.read_text(encoding="utf-8", errors="replace"), re.I):
            problems.append(f"{css.relative_to(root)}: loads a style or font from the network")
    return problems


def test_every_internal_link_resolves_and_nothing_loads_from_the_network(site, student_site):
    for root in (site[0], student_site[0]):
        problems = link_problems(root)
        assert problems == [], "\n".join(problems[:40])


def test_the_link_check_can_fail(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "a.html").write_text(
        '<p id="here"><a href="sub/b.html#there">ok</a> <a href="#here">self</a>'
        '<a href="sub/b.html#missing">bad anchor</a> <a href="gone.html">bad file</a>'
        '<a href="https://example.org/">a link is fine</a>'
        '<script src="https://cdn.example.org/mathjax.js"></script></p>', encoding="utf-8")
    (tmp_path / "sub" / "b.html").write_text('<h1 id="there">b</h1><a href="../a.html">up</a>',
                                             encoding="utf-8")
    (tmp_path / "sub" / "fonts.css").write_text(
        "@font-face { src: url('https://fonts.example.org/a.woff') }", encoding="utf-8")
    problems = link_problems(tmp_path)
    assert len(problems) == 4, problems
    assert any("fonts.css" in p for p in problems)
    assert any("no id 'missing'" in p for p in problems)
    assert any("no file 'gone.html'" in p for p in problems)
    assert any("from the network" in p for p in problems)


def test_mathjax_is_served_from_the_site(site):
    root = site[0]
    page = root / "lectures" / "L01_model.html"
    scripts = [v for tag, _, v in _parse(page).refs if tag == "script"]
    local = [s for s in scripts if s.split("?")[0].endswith("_static/mathjax/tex-chtml.js")]
    assert local, f"no local MathJax script on {page.name}: {scripts}"
    assert (root / "_static" / "mathjax" / "tex-chtml.js").is_file()
    assert list((root / "_static" / "mathjax" / "output" / "chtml" / "fonts" / "woff-v2")
                .glob("MathJax_Main-Regular.woff"))
    # nothing anywhere names a CDN, not even in inline configuration
    for html_file in root.rglob("*.html"):
        text = html_file.read_text(encoding="utf-8")
        assert "cdn.jsdelivr" not in text and "cdnjs" not in text, html_file


# --- the user guide covers the README, the schema and every proof -------------------------


def test_every_readme_section_is_on_a_guide_page():
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    sections = gfc_docs.readme_sections()
    level2 = [t for t in gfc_docs._headings(readme)
              if readme.count(f"\n## {t}\n") or readme.startswith(f"## {t}\n")]
    missing = [t for t in level2 if gfc_docs._slug(t) not in sections]
    assert level2 and missing == [], (
        f"README sections no page of docs/guide/ includes: {missing}; add an include "
        "(start-after/end-before the section's heading) to a guide page")


def test_every_proof_has_a_page():
    stubs = {p.name for p in (DOCS / "proofs").glob("*.md")} - {"index.md"}
    proofs = {p.name for p in (REPO / "proofs").glob("*.md")}
    assert stubs == proofs
    index = (DOCS / "proofs" / "index.md").read_text(encoding="utf-8")
    assert all(re.search(rf"^{re.escape(Path(n).stem)}$", index, re.M) for n in proofs)


def test_the_guide_renders_the_included_text(site):
    root = site[0]
    # a sentence of each included source, as it reads on its page
    assert "A margin is positive when the claim holds with room." in _text(
        root / "guide" / "claims.html")
    assert "Field paths use 0-based array positions" in _text(root / "guide" / "schema.html")
    assert "which gfc_verify claim checks it" in _text(root / "proofs" / "theorem1.html")
    assert "estimate how often each claim fails" in _text(root / "guide" / "sweeps.html")
    # the README's own anchor, followed to the page that renders it
    demo = _parse(root / "guide" / "report.html")
    assert any(v.startswith("claims.html#the-claims-and-their-verdicts") for _, _, v in demo.refs)


def test_repository_links_are_rewritten_for_the_site():
    sections = {"the-claims-and-their-verdicts": "guide/claims"}
    text = ("see [`premises`](proofs/premises.md), the [schema](gfc_verify/scenario/SCHEMA.md),"
            " [the verdicts](#the-claims-and-their-verdicts), [docs](docs/testing.md#the-project),"
            " [`tests/plugin_example/`](tests/plugin_example/), [web](https://toml.io/)\n"
            "```\n[kept](proofs/premises.md)\n```\n")
    out = gfc_docs.rewrite_links(text, REPO / "README.md", "guide/report", sections)
    assert "[`premises`](/proofs/premises.md)" in out
    assert "[schema](/guide/schema.md)" in out
    assert "[the verdicts](/guide/claims.md#the-claims-and-their-verdicts)" in out
    assert "[docs](/testing.md#the-project)" in out
    assert "`tests/plugin_example/`," in out and "](tests/plugin_example/)" not in out
    assert "[web](https://toml.io/)" in out
    assert "[kept](proofs/premises.md)" in out  # code is not touched
    # from inside proofs/, links are relative to proofs/
    out = gfc_docs.rewrite_links("[x](theorem1.md#step-ids) [y](../tests/data/)",
                                 REPO / "proofs" / "errata.md", "proofs/errata", sections)
    assert out == "[x](/proofs/theorem1.md#step-ids) y"


def test_plain_text_docstring_tables_become_definition_lists():
    lines = ["Keys:", "", "``a``   first, which goes on", "        on a second line",
             "``bb``  second", "", "After."]
    assert gfc_docs.column_tables(lines) == [
        "Keys:", "", "``a``", "    first, which goes on", "    on a second line",
        "``bb``", "    second", "", "", "After."]
    assert gfc_docs.ascii_maths("||d|| <= ``|x|``, `a|b`") == "\\|\\|d\\|\\| <= ``|x|``, `a|b`"


# --- the student edition -----------------------------------------------------------------


def _teaching_cells():
    """(lecture, kind, distinctive text) of every solution and instructor cell."""
    from gfc_verify import lectures

    out = []
    for path in lectures.sources():
        for cell in lectures.read_source(path).cells:
            kind = next((t for t in ("solution", "instructor") if t in lectures.tags(cell)), None)
            if kind is None:
                continue
            lines = [ln.strip() for ln in cell.source.splitlines()
                     if ln.strip() and not ln.strip().startswith(("#", "teach.check("))]
            if kind == "instructor":  # markdown: the text between its maths ($...$)
                lines = [seg.strip("> *-") for ln in lines
                         for seg in re.split(r"\$[^$]*\$", ln)]
            # the longest line: distinctive, and whole within one rendered block
            out.append((path.stem, kind, " ".join(max(lines, key=len).split())))
    return out


def test_the_student_edition_has_no_solutions_and_the_full_one_has_them(site, student_site):
    cells = _teaching_cells()
    assert {k for _, k, _ in cells} == {"solution", "instructor"}
    for lecture, kind, text in cells:
        full = _text(site[0] / "lectures" / f"{lecture}.html")
        student = _text(student_site[0] / "lectures" / f"{lecture}.html")
        plain = text
        if kind == "instructor":
            # markdown: compared without its markup, and without the quotes and
            # dashes that Sphinx's smart quotes turn typographic
            plain, full, student = (" ".join(re.sub(r"[`*_$\\\"'“”‘’"
                                                    r"–—-]", "", t).split())
                                    for t in (text, full, student))
        assert plain[:60] in full, f"{lecture}: the full site lacks its {kind} cell {plain!r}"
        assert plain[:60] not in student, f"{lecture}: the student edition shows {plain!r}"
    # what replaces a solution: the stub and the self-check
    student = _text(student_site[0] / "lectures" / "L06_recursive_feasibility.html")
    assert "answer = ..." in student and 'teach.check("L6.1"' in student


# --- in a browser, offline ---------------------------------------------------------------


@pytest.fixture(scope="module")
def browser():
    binary = find_chromium()
    if binary is None:
        pytest.skip("no Chromium found: install Debian's chromium (apt-get install -y "
                    "chromium), as .ci/run does, to test the site's mathematics in a browser")
    b = Chromium(binary)
    yield b
    b.close()


def _typeset(browser: Chromium, page: Path) -> dict:
    """Load a page with the network off; what MathJax made of its maths."""
    browser.call("Network.enable")
    browser.call("Network.emulateNetworkConditions", offline=True, latency=0,
                 downloadThroughput=-1, uploadThroughput=-1)
    browser.load(page)
    state = browser.evaluate("""
        new Promise(resolve => {
          const done = () => resolve({
            math: document.querySelectorAll('.math').length,
            typeset: document.querySelectorAll('mjx-container').length,
            untypeset: document.querySelectorAll('.math:not(:has(mjx-container))').length,
            errors: document.querySelectorAll('mjx-merror').length,
            // TeX that reached the reader as text: a $ left in the prose
            raw: Array.from(document.querySelectorAll('article p, article li'))
              .filter(e => !e.closest('pre') && e.innerText.includes('$')).length});
          const wait = (n) => (window.MathJax && MathJax.startup && MathJax.startup.promise)
            ? MathJax.startup.promise.then(done)
            : (n > 0 ? setTimeout(() => wait(n - 1), 100) : done());
          wait(100);
        })""")
    requests = [e["params"]["request"]["url"] for e in browser.events
                if e["method"] == "Network.requestWillBeSent"]
    failed = [e["params"] for e in browser.events if e["method"] == "Network.loadingFailed"]
    return {**state, "requests": requests, "failed": failed, "errors_js": browser.errors()}


@pytest.mark.parametrize("page", ["lectures/L01_model.html", "proofs/notes.html",
                                  "proofs/theorem1.html", "proofs/theorem2.html"])
def test_mathjax_typesets_a_lecture_offline(site, browser, page):
    """A lecture, the notes and the proofs with typeset inequalities: every formula
    typeset offline, no MathJax error (a TeX typo shows as one), no raw $ in the prose."""
    state = _typeset(browser, site[0] / page)
    assert state["math"] > 0 and state["typeset"] > 0, state
    assert state["untypeset"] == 0 and state["errors"] == 0 and state["raw"] == 0, state
    assert [u for u in state["requests"] if not u.startswith(("file:", "data:"))] == []
    assert state["failed"] == [] and state["errors_js"] == [], state


def test_the_browser_check_can_fail(site, browser, tmp_path):
    broken = tmp_path / "html"
    shutil.copytree(site[0], broken)
    (broken / "_static" / "mathjax" / "tex-chtml.js").unlink()
    state = _typeset(browser, broken / "lectures" / "L01_model.html")
    assert state["math"] > 0 and state["typeset"] == 0 and state["failed"], state
