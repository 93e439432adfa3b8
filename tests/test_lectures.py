"""The lecture series builds, executes under a Jupyter kernel, and renders its figures.

One module-scoped build (``gfc-verify lectures build DIR --jobs 2``, run as a
user runs it, in a fresh Python) executes every solution notebook once with
nbclient; the tests then read the executed notebooks, the student notebooks,
the HTML site and the command's output from DIR.  A failing ``assert`` in a
notebook fails the build, hence ``test_every_solution_notebook_executes``.
Nothing else here executes a solution notebook again.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("jupytext")
pytest.importorskip("nbclient")
pytest.importorskip("nbconvert")

from gfc_verify import lectures, teach  # noqa: E402
from gfc_verify.lectures import exercise_id, tags  # noqa: E402
from tests import background  # noqa: E402

SOURCES = lectures.sources()
NAMES = [p.stem for p in SOURCES]
FIGURE_CALL = re.compile(r"plt\.(subplots|figure|show)\(|\bplot_[a-z_]+\(|\bFigure\(")


@background.job("build_command")
def _lecture_build(cwd: Path) -> tuple[Path, background.Child]:
    return cwd, background.run_child(
        [sys.executable, "-m", "gfc_verify.cli", "lectures", "build", str(cwd / "site"),
         "--jobs", "2"],  # CI has 2 cores: two kernels at a time
        cwd=cwd, env=background.environment(PYTHONPATH=str(Path(__file__).resolve().parents[1])))


@pytest.fixture(scope="module")
def build_command():
    """``gfc-verify lectures build site --jobs 2`` in a fresh Python, from an empty directory:
    (that directory, the finished process).  The one execution of the series: every test
    of an executed notebook, a page or the command's output reads this build.  It starts
    when collection ends and runs beside the other tests (tests/background.py)."""
    cwd, done = background.result(_lecture_build)
    assert done.returncode == 0, done.stderr
    return cwd, done


@pytest.fixture(scope="module")
def built(build_command) -> lectures.BuildResult:
    """What the build wrote, read back from its directory (the executed solution notebooks,
    the student notebooks, the HTML pages and the rendered walkthroughs)."""
    import nbformat

    out = build_command[0] / "site"
    solutions = tuple(sorted((out / "solutions").glob("*.ipynb")))
    seconds = {m[1]: float(m[2]) for m in
               re.finditer(r"executed (\S+) in ([\d.]+) s", build_command[1].stderr)}
    return lectures.BuildResult(
        out, student=tuple(sorted((out / "student").glob("*.ipynb"))), solutions=solutions,
        html=tuple(sorted((out / "html").glob("*.html"))), seconds=seconds,
        executed={p.stem: nbformat.read(p, as_version=4) for p in solutions},
        proofs=tuple(sorted((out / "html" / "proofs").glob("*.html"))))


def _code(nb):
    return [c for c in nb.cells if c.cell_type == "code"]


def test_there_are_lectures():
    assert SOURCES, f"no L<nn>_*.py sources in {lectures.LECTURES}"


@pytest.mark.parametrize("src", SOURCES, ids=NAMES)
def test_source_layout(src):
    nb = lectures.read_source(src)
    first = nb.cells[0].source
    assert nb.cells[0].cell_type == "markdown" and first.startswith("# L")
    for heading in ("**Learning goals.**", "**Prerequisites.**", "**Time budget.**"):
        assert heading in first, f"{src.name}: opening cell lacks {heading}"
    last = nb.cells[-1].source
    assert "What the paper claims / what the numbers show" in last, src.name
    assert "proofs/" in last and "errata.md" in last, f"{src.name}: closing cell links"
    for i, cell in enumerate(_code(nb)):
        assert not any(line.lstrip().startswith(("%", "!")) for line in cell.source.splitlines()), \
            f"{src.name} code cell {i}: IPython magics or shell escapes"
        if FIGURE_CALL.search(cell.source):
            assert "figure" in tags(cell), f"{src.name} code cell {i} draws, not tagged figure"
        if "solution" in tags(cell):
            assert exercise_id(cell) in teach.CHECKS, f"{src.name}: unknown {exercise_id(cell)}"


def _names(src: str, ctx) -> set[str]:
    import ast

    return {n.id for n in ast.walk(ast.parse(src)) if isinstance(n, ast.Name)
            and isinstance(n.ctx, ctx)}


@pytest.mark.parametrize("src", SOURCES, ids=NAMES)
def test_no_later_cell_needs_a_solution(src):
    """Student notebooks run top to bottom with exercises open: nothing after a
    solution may use a name that only the solution defines."""
    import ast

    only_in_solutions: set[str] = set()
    for cell in _code(lectures.read_source(src)):
        if "solution" in tags(cell):
            only_in_solutions |= _names(cell.source, ast.Store) - {"answer"}
        else:
            used = _names(cell.source, ast.Load) - _names(cell.source, ast.Store)
            assert not used & only_in_solutions, (src.name, used & only_in_solutions)
            only_in_solutions -= _names(cell.source, ast.Store)


def test_every_solution_notebook_executes(built):
    # Every cell ran (a failing assert fails the build); no cell may exceed
    # lectures.CELL_TIMEOUT_S.  Times are reported, not asserted (the guide).
    assert sorted(built.executed) == NAMES == sorted(built.seconds)
    for name, nb in built.executed.items():
        ran = [bool(c.execution_count) for c in _code(nb) if c.source.strip()]
        assert ran and all(ran), f"{name}: a code cell never ran"
    print({name: f"{s:.0f} s" for name, s in sorted(built.seconds.items())})


@pytest.mark.parametrize("name", NAMES)
def test_every_figure_cell_renders_a_png(built, name):
    figures = [c for c in _code(built.executed[name]) if "figure" in tags(c)]
    for i, cell in enumerate(figures):
        kinds = {k for out in cell.outputs for k in out.get("data", {})}
        assert "image/png" in kinds, f"{name}: figure cell {i} has no image/png ({kinds})"


@pytest.mark.parametrize("name", NAMES)
def test_every_solution_passes_its_self_check(built, name):
    for cell in _code(built.executed[name]):
        if "solution" in tags(cell):
            text = "".join(o.get("text", "") for o in cell.outputs)
            assert f"{exercise_id(cell)}: correct." in text, (name, exercise_id(cell), text)


def test_student_notebooks_hold_no_solutions_and_no_hints(built):
    import nbformat

    for path in built.student:
        nb = nbformat.read(path, as_version=4)
        src = lectures.read_source(lectures.LECTURES / f"{path.stem}.py")
        solutions = [c for c in src.cells if "solution" in tags(c)]
        stubs = [c for c in nb.cells if "exercise" in tags(c)]
        assert len(stubs) == len(solutions) > 0, path.name
        assert not [c for c in nb.cells if {"solution", "instructor"} & set(tags(c))]
        for sol, stub in zip(solutions, stubs, strict=True):
            assert "answer = ...\n" in stub.source
            assert stub.source.rstrip().splitlines()[-1] == sol.source.rstrip().splitlines()[-1]
            body = [ln for ln in sol.source.splitlines()[:-1] if ln.strip()]
            assert not any(ln in stub.source for ln in body if not ln.startswith("#")), path.name
        assert all(c.get("outputs", []) == [] for c in _code(nb))


def test_a_student_notebook_runs_and_rejects_a_wrong_answer(built, tmp_path):
    """The student version of L1 runs top to bottom; its self-check rejects a wrong answer."""
    import nbformat

    path = next(p for p in built.student if p.stem.startswith("L01"))
    nb = nbformat.read(path, as_version=4)
    stub = next(c for c in nb.cells if exercise_id(c) == "L1.1")
    stub.source = stub.source.replace("answer = ...", "answer = (3, 1.0)")
    done = lectures.execute(nb, tmp_path)
    text = "".join(o.get("text", "") for c in _code(done) for o in c.outputs)
    assert "L1.1: not yet. the pair (k, t_star) is not right." in text
    assert "L1.2: not answered yet" in text


def test_html_site_embeds_every_figure(built):
    pages = {p.stem: p for p in built.html}
    assert "index" in pages
    index = pages["index"].read_text(encoding="utf-8")
    for name in NAMES:
        assert f'href="{name}.html"' in index
        html = pages[name].read_text(encoding="utf-8")
        n_fig = sum("figure" in tags(c) for c in _code(built.executed[name]))
        assert html.count("data:image/png;base64,") >= n_fig, name


def _proof_links_resolve_to_typeset_pages(pages) -> int:
    """Every link of ``pages`` to a walkthrough opens a rendered page of the build (not
    raw Markdown), its fragment an anchor of that page, the page served MathJax from
    the build itself; the number of links checked."""
    n = 0
    for page in pages:
        text = page.read_text(encoding="utf-8")
        assert not re.findall(r'href="[^"]*proofs/[^"]*\.md', text), page.name
        # from a lecture page, proofs/NAME.html; from a walkthrough, a sibling NAME.html
        prefix = "" if page.parent.name == "proofs" else "proofs/"
        for target, frag in re.findall(rf'href="({prefix}[\w.-]+\.html)(?:#([^"]*))?"', text):
            if (page.parent / target).resolve() == page.resolve():
                continue
            dest = (page.parent / target).resolve()
            assert dest.is_file() and dest.parent.name == "proofs", (page.name, target)
            html = dest.read_text(encoding="utf-8")
            if frag:
                assert f'id="{frag}"' in html, (page.name, target, frag)
            script = re.search(r'<script src="([^"]*tex-chtml\.js)"', html).group(1)
            assert (dest.parent / script).resolve().is_file(), (target, script)
            n += 1
    return n


def test_links_to_proofs_open_rendered_pages_inside_the_build(built):
    assert built.proofs
    assert _proof_links_resolve_to_typeset_pages(built.html) > 0
    assert _proof_links_resolve_to_typeset_pages(built.proofs) > 0  # proofs link each other


def test_the_proof_link_check_can_fail(tmp_path):
    (tmp_path / "proofs").mkdir()
    (tmp_path / "L.html").write_text('<a href="proofs/t.html#x">t</a>')
    with pytest.raises(AssertionError):  # no such page
        _proof_links_resolve_to_typeset_pages([tmp_path / "L.html"])
    (tmp_path / "proofs" / "t.html").write_text('<script src="../mathjax/tex-chtml.js">')
    with pytest.raises(AssertionError):  # no anchor x, no MathJax beside it
        _proof_links_resolve_to_typeset_pages([tmp_path / "L.html"])
    (tmp_path / "M.html").write_text('<a href="../proofs/t.md">raw</a>')
    with pytest.raises(AssertionError):  # raw Markdown
        _proof_links_resolve_to_typeset_pages([tmp_path / "M.html"])


def test_build_command_writes_student_and_solution_notebooks(tmp_path, capsys):
    from gfc_verify.cli import main

    assert main(["lectures", "build", str(tmp_path), "--no-execute", "--only", "L01"]) == 0
    assert (tmp_path / "student" / "L01_model.ipynb").is_file()
    assert (tmp_path / "solutions" / "L01_model.ipynb").is_file()
    assert not (tmp_path / "html").exists()
    assert main(["lectures", "build", str(tmp_path), "--source", str(tmp_path)]) == 2
    assert "no lecture sources" in capsys.readouterr().err


def test_a_wheel_carries_the_course_and_the_build_finds_it(gfc_wheel, tmp_path):
    """``pip install .`` then ``gfc-verify lectures build DIR``, without ``--source``.

    The wheel is built from a copy of the checkout (no network, no build
    isolation), unpacked, and the command is run from the unpacked package
    alone (no checkout on ``sys.path``), without executing the notebooks.
    """
    import subprocess
    import sys
    import zipfile
    from pathlib import Path

    whl = gfc_wheel
    names = set(zipfile.ZipFile(whl).namelist())
    for p in lectures.sources():
        assert f"gfc_verify/course/lectures/{p.name}" in names, p.name
    assert "gfc_verify/course/proofs/theorem1.md" in names
    assert "gfc_verify/course/proofs/variant-exact-vo.md" in names  # L12 reads it
    assert not [n for n in names if n.startswith("tests/")]  # the answer methods stay out
    _assert_no_answer_key(zipfile.ZipFile(whl))

    site = tmp_path / "site"
    zipfile.ZipFile(whl).extractall(site)
    out = tmp_path / "out"
    env = {"PATH": "/usr/bin:/bin", "PYTHONPATH": str(site), "HOME": str(tmp_path)}
    probe = ("import gfc_verify.lectures as L, sys; "
             "assert L.__file__.startswith(sys.argv[1]), L.__file__; "
             "print(L.course_root())")
    where = subprocess.run([sys.executable, "-c", probe, str(site)], cwd=tmp_path, env=env,
                           check=True, capture_output=True, text=True).stdout.strip()
    assert Path(where) == site / "gfc_verify" / "course"
    res = subprocess.run([sys.executable, "-m", "gfc_verify.cli", "lectures", "build",
                          str(out), "--no-execute"], cwd=tmp_path, env=env,
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert sorted(p.stem for p in (out / "student").glob("*.ipynb")) == NAMES
    assert (out / "proofs" / "theorem1.md").is_file()
    assert not (out / "solutions").exists() and "no solution notebooks" in res.stdout


def _solution_lines() -> set[str]:
    """The code lines of the worked solutions (not comments, not the self-check line, none
    that also occurs outside a solution cell) and the instructor cells' text."""
    sol, other = set(), set()
    for p in lectures.sources():
        for c in lectures.read_source(p).cells:
            lines = {ln.strip() for ln in c.source.splitlines() if len(ln.strip()) > 12}
            if "solution" in tags(c):
                sol |= {ln for ln in lines if not ln.startswith(("#", "teach.check("))}
            elif "instructor" in tags(c):
                sol |= {ln for ln in lines if ln.startswith("# *Instructor")}
            else:
                other |= lines
    return sol - other


def _assert_no_answer_key(whl) -> None:
    """No file of the wheel holds the instructor's answer module or a keyed answer in
    clear (to 6 significant digits), and no course file a worked solution or a hint."""
    from tests.teach_answers import ANSWERS

    names = whl.namelist()
    assert not [n for n in names if "teach_answers" in n]
    numbers = []
    for kind, values in ANSWERS.values():
        for v in values():
            parts = zip(kind, v, strict=True) if isinstance(kind, tuple) else [(kind, v)]
            numbers += [x for k, x in parts if k == "number"]
    # 6 significant digits, where the value has that many (a round value matches by chance)
    digits = {d for d in (f"{x:.6g}" for x in numbers) if len(d.replace(".", "").lstrip("0")) >= 5}
    assert len(digits) >= 8, digits
    solutions = _solution_lines()
    assert len(solutions) > 20
    for n in names:
        if n.endswith((".py", ".md", ".txt", ".json", ".toml")):
            text = whl.read(n).decode("utf-8", errors="replace")
            if "/course/" in n:  # (the package's own code shares generic lines with them)
                if n.endswith(".py"):  # (the README documents the tags)
                    assert 'tags=["solution"]' not in text and '"instructor"' not in text, n
                leaked = [ln for ln in solutions if ln in text]
                assert not leaked, (n, leaked[:3])
            assert not [d for d in digits if d in text], n


def test_the_answer_key_check_can_fail(tmp_path):
    import zipfile

    src = lectures.sources()[1]  # L01: worked solutions
    for content in (src.read_text(encoding="utf-8"), "x = 2.54951\n"):
        path = tmp_path / "w.whl"
        with zipfile.ZipFile(path, "w") as z:
            z.writestr("gfc_verify/course/lectures/L.py", content)
        with pytest.raises(AssertionError):
            _assert_no_answer_key(zipfile.ZipFile(path))


def test_the_student_edition_of_a_source_is_the_student_notebook():
    """setup.py's text rewrite (gfc_verify.course_edition) and student_notebook agree."""
    import jupytext

    from gfc_verify.course_edition import student_source

    for p in lectures.sources():
        full = lectures.read_source(p)
        text = student_source(p.read_text(encoding="utf-8"))
        assert 'tags=["solution"]' not in text
        ed = jupytext.reads(text, fmt="py:percent")
        want = lectures.student_notebook(full)
        assert [(c.cell_type, c.source, tags(c), exercise_id(c)) for c in ed.cells] == \
            [(c.cell_type, c.source, tags(c), exercise_id(c)) for c in want.cells], p.name


@pytest.mark.slow  # a wheel, a venv and one executed lecture: about a minute of wall time
def test_the_wheel_in_a_fresh_venv_builds_and_executes_the_course(gfc_wheel, tmp_path):
    """The release check: ``pip install <wheel>`` in a new venv, then ``gfc-verify lectures
    build`` through the venv's own console script, from a directory with no checkout.

    Offline: pip installs the wheel alone (``--no-deps --no-index``) and the venv
    reaches the dependencies through a ``.pth`` line naming this environment's
    site-packages (its ``.pth`` files, among them an editable install of a checkout,
    are not processed that way, so gfc_verify comes from the wheel only), and
    ``JUPYTER_PATH`` to its ``share/jupyter`` (nbconvert's templates).  Every
    lecture is written, and one (L00) is executed under a kernel of the new venv.
    """
    import sysconfig
    import venv

    whl = gfc_wheel
    env_dir = tmp_path / "fresh"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    py, cli = env_dir / "bin" / "python", env_dir / "bin" / "gfc-verify"
    site = Path(subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()"
                                "['purelib'])"], check=True, capture_output=True,
                               text=True).stdout.strip())
    (site / "shared_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(whl)],
                   check=True, capture_output=True)
    # nbconvert's templates are data files its own install would put in the venv's share/
    env = {"PATH": f"{env_dir / 'bin'}:/usr/bin:/bin", "HOME": str(tmp_path),
           "VIRTUAL_ENV": str(env_dir), "JUPYTER_PATH": str(Path(sys.prefix, "share", "jupyter"))}
    work = tmp_path / "work"
    work.mkdir()
    where = subprocess.run([str(py), "-c", "import gfc_verify; print(gfc_verify.__file__)"],
                           cwd=work, env=env, check=True, capture_output=True,
                           text=True).stdout.strip()
    assert Path(where).is_relative_to(site), where  # the wheel's copy, not a checkout
    out = work / "course"
    res = subprocess.run([str(cli), "lectures", "build", str(out), "--no-execute"], cwd=work,
                         env=env, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert sorted(p.stem for p in (out / "student").glob("*.ipynb")) == NAMES
    res = subprocess.run([str(cli), "lectures", "build", str(out), "--only", "L00"], cwd=work,
                         env=env, capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr
    # the wheel's course is the student edition: it executes with the exercises open
    assert not (out / "solutions").exists()
    page = (out / "html" / "L00_tour.html").read_text(encoding="utf-8")
    assert "L0.1: not answered yet" in page and "L0.2: not answered yet" in page
    assert (out / "html" / "proofs" / "theorem1.html").is_file()
    assert (out / "proofs" / "theorem1.md").is_file()


def test_the_binder_configuration_builds_the_student_course(tmp_path, monkeypatch):
    """binder/ (repo2docker): the package's Python, an extra that exists, and the build
    commands of postBuild run as written (the pip line is not: it needs the network)."""
    import shlex
    import tomllib

    from gfc_verify.cli import main

    root = Path(__file__).resolve().parent.parent
    project = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    env = (root / "binder" / "environment.yml").read_text(encoding="utf-8")
    assert f"python={project['requires-python'].removeprefix('>=')}" in env
    post = [ln.strip() for ln in (root / "binder" / "postBuild").read_text().splitlines()
            if ln.strip() and not ln.lstrip().startswith("#")]
    pip = next(ln for ln in post if ln.startswith("pip install"))
    extras = re.findall(r"\.\[([a-z,]+)\]", pip)
    assert extras and set(extras[0].split(",")) <= set(project["optional-dependencies"])
    monkeypatch.chdir(tmp_path)
    for line in post:
        if line.startswith("gfc-verify "):
            assert main(shlex.split(line)[1:]) == 0, line
        elif line.startswith("rm -rf "):
            import shutil

            shutil.rmtree(tmp_path / line.split()[-1])
    assert sorted(p.stem for p in (tmp_path / "course" / "student").glob("*.ipynb")) == NAMES
    assert not (tmp_path / "course" / "solutions").exists()


#: Why the series does not run in JupyterLite (Pyodide): core dependencies with no
#: Pyodide build.  lectures/README.md ("JupyterLite") gives the answer; when no
#: blocker is left, this test fails so that the answer is revisited.
PYODIDE_BLOCKERS = {"qoco": "no Pyodide (wasm32) build published"}


def test_the_jupyterlite_answer_still_holds():
    import tomllib

    root = Path(__file__).resolve().parent.parent
    deps = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8"))
    names = {re.split(r"[<>=!~ \[]", d, maxsplit=1)[0].lower()
             for d in deps["project"]["dependencies"]}
    left = set(PYODIDE_BLOCKERS) & names
    assert left, ("no core dependency blocks Pyodide any more: try the series in "
                  "JupyterLite and revisit lectures/README.md")
    readme = (root / "lectures" / "README.md").read_text(encoding="utf-8")
    assert "JupyterLite" in readme and all(f"`{n}`" in readme for n in left)


def test_the_html_pages_typeset_maths_offline(built):
    """An executed lecture's page, opened in Chromium with the network off: MathJax is
    served from DIR/html/mathjax, every formula typeset, nothing requested from a CDN."""
    from tests.browser import Chromium, find_chromium
    from tests.test_docs import _typeset

    (page,) = [p for p in built.html if p.stem.startswith("L01")]
    text = page.read_text(encoding="utf-8")
    cdn = re.findall(r"https://cdnjs[^\"' ]+", text)
    assert all("mermaid" in u for u in cdn), cdn  # mermaid is imported only for a diagram
    assert (built.out / "html" / "mathjax" / "tex-chtml.js").is_file()
    binary = find_chromium()
    if binary is None:
        pytest.skip("no Chromium found (apt-get install -y chromium, as .ci/run does)")
    b = Chromium(binary)
    try:
        state = _typeset(b, page)
        # the walkthrough the lecture links, rendered in the build: its maths typeset too
        proof = built.out / "html" / "proofs" / "theorem1.html"
        assert 'href="proofs/theorem1.html"' in text
        proof_state = _typeset(b, proof)
        leftover = b.evaluate("""Array.from(document.querySelectorAll('p, li'))
            .filter(e => !e.closest('pre, code') && e.innerText.includes('$')).length""")
    finally:
        b.close()
    displays = re.findall(r"\$\$.+?\$\$", lectures.course_file("proofs/theorem1.md")
                          .read_text(encoding="utf-8"), flags=re.S)
    assert proof_state["typeset"] >= len(displays) > 0, proof_state
    assert proof_state["errors"] == 0 and proof_state["errors_js"] == [], proof_state
    assert leftover == 0  # no TeX left as text
    assert [u for u in proof_state["requests"] if not u.startswith(("file:", "data:"))] == []
    # every formula of the markdown typeset: the $$ displays and the $ inline ones (the
    # latter only with the page's MathJax 3 configuration; MathJax's default has none)
    md = "\n".join(c.source for c in lectures.solution_notebook(
        lectures.read_source(lectures.LECTURES / "L01_model.py")).cells
        if c.cell_type == "markdown")
    displays = re.findall(r"\$\$.+?\$\$", md, flags=re.S)
    inline = re.findall(r"\$[^$]+\$", re.sub(r"\$\$.+?\$\$", "", md, flags=re.S))
    assert inline and state["typeset"] == len(displays) + len(inline), state
    assert state["errors"] == 0 and state["errors_js"] == [], state
    assert [u for u in state["requests"] if not u.startswith(("file:", "data:"))] == []


def _list_markers_inside_inline_maths(markdown: str) -> list[str]:
    """Lines that start with "+ ", "- " or "* " while an inline $...$ is open: Markdown
    reads them as list items and the formula breaks (a $$ display block is safe)."""
    bad, open_inline, in_display = [], False, False
    for line in markdown.splitlines():
        if in_display:
            in_display = "$$" not in line
            continue
        if line.lstrip().startswith("$$") and not open_inline:
            in_display = line.count("$$") == 1  # opened here, closed on a later line
            continue
        if open_inline and re.match(r"\s*[-+*] ", line):
            bad.append(line)
        open_inline ^= line.replace("$$", "").count("$") % 2 == 1
    return bad


@pytest.mark.parametrize("src", SOURCES, ids=NAMES)
def test_no_formula_breaks_into_a_list_item(src):
    nb = lectures.read_source(src)
    for cell in nb.cells:
        if cell.cell_type == "markdown":
            assert not _list_markers_inside_inline_maths(cell.source), (src.name, cell.source)


def test_the_list_marker_check_can_fail():
    assert _list_markers_inside_inline_maths("a $x = y\n+ z$ b") == ["+ z$ b"]
    assert _list_markers_inside_inline_maths("$$x = y\n+ z$$\n") == []
    assert _list_markers_inside_inline_maths("$x$ and\n+ a list item\n") == []


#: Statements the lectures must not make: each was true of an older toolkit, or
#: never true of the paper.
STALE = {
    r"variant plug-in API (does not exist|is not there)|plug-in API (lands|exists)":
        "the variant API exists (gfc_verify/variants/)",
    r"needs a code change": "a repair is a variant module (L12)",
    r"which verifies Theorem 1": "the paper does not say this; quote it verbatim (L7)",
    r"\bissue\s*#?\d+": "no internal references in course material",
    r"DARE-like": "the paper's P is a heuristic, not a DARE solution",
    r"can be a CLF|u_\{max\} = v_\{max\}\$ \(the paper": "statements corrected in L1 and L6",
}


def _course_texts():
    from pathlib import Path

    root = Path(lectures.LECTURES)
    return [*sorted(root.glob("L[0-9][0-9]_*.py")), root / "README.md"]


@pytest.mark.parametrize("pattern", list(STALE), ids=list(STALE.values()))
def test_no_stale_or_invented_statement_in_the_course(pattern):
    hits = [f"{p.name}:{i}: {line.strip()}" for p in _course_texts()
            for i, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1)
            if re.search(pattern, line, flags=re.IGNORECASE)]
    assert not hits, f"{STALE[pattern]}:\n" + "\n".join(hits)


def test_the_stale_statement_check_can_fail():
    """The patterns match the sentences they were written against."""
    old = ["**Plainly: the variant plug-in API is not there yet.**",
           "Two repairs: impose (22.c) at $l = N$ (needs a code change: not expressible",
           '# The paper, under Fig. 5: "the Lyapunov function ... decreases monotonically,'
           '\n# which verifies Theorem 1".',
           # cites an issue number on purpose: the pattern must catch it
           "quantities: issue 8 evaluates the claims only on solved rows",
           "The paper keeps a DARE-like terminal *cost* shape"]
    for text in old:
        assert any(re.search(p, text, flags=re.IGNORECASE) for p in STALE), text


def test_quotations_of_the_paper_are_verbatim():
    """Every double-quoted phrase of L7 that names Figure 5 occurs in the paper's text."""
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    # shared/ sits beside the clone (CI) or at the workplace's root (a session)
    found = [p for d in (root.parent / "shared", Path("/work/shared"))
             for p in sorted((d / "paper").glob("*.txt"))]
    if not found:
        pytest.skip("the paper's text is not on this machine")
    text = " ".join(found[0].read_text(encoding="utf-8").split())
    src = (Path(lectures.LECTURES) / "L07_theorem1_paper.py").read_text(encoding="utf-8")
    prose = " ".join(line.lstrip("# ").strip() for line in src.splitlines()
                     if line.startswith("#"))
    # each quotation around a phrase the lecture quotes: from the nearest quote
    # mark before it to the nearest after it
    quotes = []
    for m in re.finditer(r"Figure 5\(a\)|monotonically decreases", prose):
        left, right = prose.rfind('"', 0, m.start()), prose.find('"', m.end())
        quotes.append(prose[left + 1:right])
    assert len(quotes) >= 2
    # the lecture writes the paper's symbols in LaTeX: compare on the words around them
    for q in quotes:
        for words in re.split(r"\$[^$]*\$", q):
            words = " ".join(words.split()).strip(" .")
            if len(words) > 10:
                assert words in text, words


def test_a_lecture_build_prints_no_kernel_warnings(build_command):
    """The kernels run over IPC sockets in a private directory: ipykernel's warning about
    unencrypted TCP (once per kernel) and its shutdown notice never reach the user."""
    cwd, out = build_command
    assert "IPKernelApp" not in out.stderr and "WARNING" not in out.stderr, out.stderr
    assert sorted(p.name for p in cwd.iterdir()) == ["site"]  # no socket files left
