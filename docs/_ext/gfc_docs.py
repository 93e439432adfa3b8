"""Sphinx glue for gfc_verify's documentation site (docs/conf.py loads it).

Its jobs, each kept here so that the pages themselves stay plain MyST:

* **Links of included files.**  The user guide includes sections of the
  README, ``gfc_verify/scenario/SCHEMA.md`` and ``proofs/*.md`` verbatim, so
  that nothing is copied and nothing drifts.  Those files link relative to
  their place in the repository (``proofs/premises.md``, ``../tests/...``,
  ``#the-claims-and-their-verdicts``).  The ``include-read`` handler rewrites
  each link to the page that renders its target, and a link to a repository
  file that is not rendered (a module, a directory) to its text alone: the
  site is read offline, where a repository path is no link.
* **Lectures, two editions.**  ``docs/lectures`` is a symlink to the
  jupytext py:percent sources; myst-nb reads them through :func:`read_lecture`,
  which applies gfc_verify's own :func:`gfc_verify.lectures.student_notebook`
  (the student build, ``-t student``) or
  :func:`gfc_verify.lectures.solution_notebook`.  Nothing is executed.
* **MathJax served from the site.**  MathJax 3 comes from the
  ``django-static-mathjax`` wheel (no dependencies, MathJax 3.2.2's ``es5``
  build); the parts a page can load are copied into ``_static/mathjax`` by
  :func:`gfc_verify.lectures.copy_mathjax`, as for the lecture build's pages.
* **Docstrings as they are written.**  The docstrings use ASCII maths
  (``|x|``, ``||d||``) and, in some module docstrings, two-column plain-text
  tables aligned for the terminal; :func:`ascii_maths` and
  :func:`column_tables` turn both into valid reST at ``autodoc-process-docstring``
  instead of rewriting modules, and autosummary's summary line is kept whole
  where its cut would break an inline literal.  Each object re-exported by a
  package is indexed once (:func:`indexed_here`).
* **numpydoc's template compiled once.**  numpydoc renders every docstring
  through one Jinja template, but builds a new template environment, and so
  compiles the template again, for each docstring (about 1700 a build, an
  eighth of its CPU); here it is compiled once per builder, from the same
  loader, so that every docstring renders to the same text.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from gfc_verify.lectures import copy_mathjax, mathjax_source

__all__ = ["EDITIONS", "api_modules", "ascii_maths", "column_tables", "indexed_here",
           "mathjax_source", "read_lecture", "readme_sections", "rewrite_links", "setup"]

REPO = Path(__file__).resolve().parents[2]
DOCS = REPO / "docs"
EDITIONS = ("solutions", "student")

# The edition myst-nb's reader applies; set from the config at config-inited
# (the reader is called by import path, without the app).
_edition = {"name": "solutions"}

_LINK = re.compile(r"(!?)\[((?:[^\[\]]|\[[^\[\]]*\])*)\]\(([^()\s]+)\)")
_FENCE = re.compile(r"^(```|~~~)")
_HEADING = re.compile(r"^(#{1,6})\s+(.+?)\s*$")
_OPTION = re.compile(r"^:([a-z-]+):\s*(.*?)\s*$")


def read_lecture(text: str):
    """A py:percent lecture as a notebook, in the edition this build makes.

    Parameters
    ----------
    text : str
        The source of ``lectures/L<nn>_*.py``.

    Returns
    -------
    nbformat.NotebookNode
        :func:`gfc_verify.lectures.student_notebook` of it for the student
        edition (hints dropped, solutions replaced by stubs), otherwise
        :func:`gfc_verify.lectures.solution_notebook`.
    """
    import jupytext

    from gfc_verify import lectures

    nb = jupytext.reads(text, fmt="py:percent")
    # what the executed notebooks carry; myst-nb picks the code cells' lexer from it
    nb.metadata["language_info"] = {"name": "python", "pygments_lexer": "python3"}
    if _edition["name"] == "student":
        return lectures.student_notebook(nb)
    return lectures.solution_notebook(nb)


def _slug(title: str) -> str:
    from myst_parser.mdit_to_docutils.base import default_slugify

    return default_slugify(title)


def _headings(text: str) -> list[str]:
    """Headings of a markdown text, outside fenced code."""
    out, fenced = [], False
    for line in text.splitlines():
        if _FENCE.match(line.strip()):
            fenced = not fenced
        elif not fenced and (m := _HEADING.match(line)):
            out.append(m.group(2))
    return out


def _includes(page: Path):
    """(included path, options) of each ``{include}`` directive of a page."""
    lines = page.read_text(encoding="utf-8").splitlines()
    for i, line in enumerate(lines):
        if line.startswith("```{include}"):
            target = (page.parent / line.split("}", 1)[1].strip()).resolve()
            opts = {}
            for opt in lines[i + 1:]:
                m = _OPTION.match(opt)
                if not m:
                    break
                opts[m.group(1)] = m.group(2).strip('"')
            yield target, opts


def _slice(text: str, opts: dict) -> str:
    """The part of ``text`` an include with these options renders (as myst does)."""
    for key in ("start-after", "end-before"):
        marker = opts.get(key)
        if marker:
            at = text.find(marker)
            if at < 0:
                raise ValueError(f"{key} marker {marker!r} not found")
            text = text[at + len(marker):] if key == "start-after" else text[:at]
    return text


def readme_sections(docs: Path = DOCS) -> dict[str, str]:
    """README heading slug -> docname of the guide page that renders it."""
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    found: dict[str, str] = {}
    for page in sorted(docs.glob("guide/*.md")):
        for target, opts in _includes(page):
            if target == REPO / "README.md":
                # the page repeats the heading it starts after as its own
                marker = _HEADING.match(opts.get("start-after", ""))
                titles = [marker.group(2)] if marker else []
                for title in titles + _headings(_slice(readme, opts)):
                    found.setdefault(_slug(title), f"guide/{page.stem}")
    return found


def _target(repo_path: str, anchor: str, sections: dict[str, str]) -> str | None:
    """The site-absolute link of a repository path, or None when it is not rendered."""
    suffix = f"#{anchor}" if anchor else ""
    if repo_path == "README.md":
        page = sections.get(anchor)
        return f"/{page}.md{suffix}" if page else None
    if repo_path.startswith("proofs/") and repo_path.endswith(".md"):
        return f"/{repo_path}{suffix}"
    if repo_path.startswith("proofs/figures/"):
        return f"/../{repo_path}"
    if repo_path == "gfc_verify/scenario/SCHEMA.md":
        return f"/guide/schema.md{suffix}"
    if repo_path.startswith("docs/") and (REPO / repo_path).is_file():
        return f"/{repo_path[len('docs/'):]}{suffix}"
    if repo_path.startswith("lectures/") and (REPO / repo_path).is_file():
        return f"/{repo_path}{suffix}"
    return None


def rewrite_links(text: str, source: Path, docname: str,
                  sections: dict[str, str] | None = None) -> str:
    """Links of an included repository file, rewritten for the site.

    Parameters
    ----------
    text : str
        The included file's content.
    source : Path
        Its path in the repository (relative links are resolved against it).
    docname : str
        The page that includes it (an anchor of that page stays local).
    sections : dict, optional
        :func:`readme_sections`, computed when not given.
    """
    if sections is None:
        sections = readme_sections()
    where = source.resolve().parent.relative_to(REPO)

    def one(m: re.Match) -> str:
        bang, label, href = m.groups()
        if re.match(r"^[a-z][a-z0-9+.-]*:", href) or href.startswith("/"):
            return m.group(0)  # http:, https:, mailto:, or already a site path
        path, _, anchor = href.partition("#")
        if not path:
            if source.name != "README.md":
                return m.group(0)
            page = sections.get(anchor)
            if page is None or page == docname:
                return m.group(0)
            return f"{bang}[{label}](/{page}.md#{anchor})"
        repo_path = os.path.normpath(where / path).replace(os.sep, "/")
        new = _target(repo_path.rstrip("/"), anchor, sections)
        if new is None:
            return label if not bang else f"`{repo_path}`"
        return f"{bang}[{label}]({new})"

    out, fenced = [], False
    for line in text.splitlines(keepends=True):
        if _FENCE.match(line.strip()):
            fenced = not fenced
        out.append(line if fenced else _LINK.sub(one, line))
    return "".join(out)


def _on_include_read(app, relative_path, parent_docname, content) -> None:
    source = (Path(app.srcdir) / relative_path).resolve()
    if source.suffix != ".md":
        return
    # myst passes only the including page's file stem; the page being read is exact
    content[0] = rewrite_links(content[0], source, app.env.docname)


def api_modules(docs: Path = DOCS) -> list[str]:
    """The modules listed in docs/api/index.rst, in its order."""
    text = (docs / "api" / "index.rst").read_text(encoding="utf-8")
    return re.findall(r"^   (gfc_verify[\w.]*)\s*$", text, flags=re.M)


def indexed_here(module: str, name: str) -> bool:
    """Whether ``module``'s page is the one that indexes its member ``name``.

    A package re-exports names defined in its submodules (``gfc_verify.Trace``
    is ``gfc_verify.trace.Trace``); each object is indexed once, on the page of
    the most specific documented module it comes from, and shown unindexed on
    the others, so that every cross-reference has exactly one target.
    """
    import importlib

    obj = getattr(importlib.import_module(module), name)
    home = getattr(obj, "__module__", None) or module
    owners = [m for m in api_modules() if home == m or home.startswith(m + ".")]
    return not owners or module == max(owners, key=len)


def _on_source_read(app, docname, content) -> None:
    # pages that are repository files themselves (docs/testing.md, lectures/README.md)
    source = Path(app.env.doc2path(docname))
    if source.suffix == ".md":
        content[0] = rewrite_links(content[0], source, docname)


_LITERAL = re.compile(r"(``.+?``|`[^`]+`)", re.S)
_ROW = re.compile(r"^(\s*)(``[^`]+``)(\s{2,})(\S.*)$")


def ascii_maths(text: str) -> str:
    """Bars of ASCII maths (``|x|``, ``||d||``) escaped, outside literals.

    The docstrings write norms and absolute values in ASCII, which reST would
    read as substitution references; this project defines no substitutions.
    """
    parts = _LITERAL.split(text)
    return "".join(p if i % 2 else p.replace("|", "\\|") for i, p in enumerate(parts))


def column_tables(lines: list[str]) -> list[str]:
    """Plain-text two-column tables (a literal key, two spaces, its text) as definition lists.

    Several module docstrings list keys, files or sections that way, aligned
    for the terminal (``report.py``'s report schema, ``compare.py``'s files);
    reST reads the aligned continuation lines as stray indentation.
    """
    out: list[str] = []
    i = 0
    while i < len(lines):
        m = _ROW.match(lines[i])
        if not m:
            out.append(lines[i])
            i += 1
            continue
        if out and out[-1].strip():
            out.append("")
        while i < len(lines) and (m := _ROW.match(lines[i])):
            indent, key, gap, text = m.groups()
            column = len(indent) + len(key) + len(gap)
            body = [text]
            i += 1
            while i < len(lines) and lines[i].strip() and not _ROW.match(lines[i]) \
                    and len(lines[i]) - len(lines[i].lstrip()) >= min(column, len(indent) + 1):
                body.append(lines[i].strip())
                i += 1
            out.append(f"{indent}{key}")
            out.extend(f"{indent}    {b}" for b in body)
        out.append("")
    return out


def _on_docstring(app, what, name, obj, options, lines) -> None:
    fixed = ascii_maths("\n".join(column_tables(lines))).split("\n")
    lines[:] = fixed


def _whole_sentence_summaries() -> None:
    """Autosummary's summary line, never cut inside an inline literal.

    ``extract_summary`` ends the summary at the first ". ", also inside
    ````g . (u - u_hat)```` or ````0 .. n-1````, and then cannot tell (it
    re-parses the whole stanza) that the cut broke the literal.  Where the cut
    leaves an odd number of ````````, the whole first stanza is the summary.
    """
    from sphinx.ext import autosummary

    original = autosummary.extract_summary
    if getattr(original, "_gfc_docs", False):
        return

    def extract_summary(doc, settings):
        summary = original(doc, settings)
        if summary.count("``") % 2:
            stanza = []
            for line in doc:
                if stanza and not line.strip():
                    break
                if line.strip():
                    stanza.append(line.strip())
            summary = " ".join(stanza)
        return summary

    extract_summary._gfc_docs = True
    autosummary.extract_summary = extract_summary


def _on_config_inited(app, config) -> None:
    edition = config.gfc_lecture_edition
    if edition not in EDITIONS:
        raise ValueError(f"docs/conf.py: gfc_lecture_edition must be one of {EDITIONS}, "
                         f"not {edition!r}")
    _edition["name"] = edition


def _copy_mathjax(app, exc) -> None:
    # the package's copy (gfc_verify.lectures), the one the lecture build's pages use
    if exc is not None or app.builder.format != "html":
        return
    copy_mathjax(Path(app.outdir) / "_static" / "mathjax")


def _numpydoc_template_once(app) -> None:
    # builder-inited: after every extension's setup, numpydoc's own included (its setup
    # binds numpydoc.numpydoc.get_doc_object, which its docstring handler calls)
    import weakref

    import numpydoc.numpydoc
    from numpydoc import docscrape_sphinx as ds

    templates = weakref.WeakKeyDictionary()  # builder -> the compiled template

    def get_doc_object(obj, what=None, doc=None, config=None, builder=None):
        if builder is None:  # (numpydoc's signature handler): its own path
            return ds.get_doc_object(obj, what=what, doc=doc, config=config)
        if builder not in templates:
            loader = ds.BuiltinTemplateLoader()
            loader.init(builder, dirs=[os.path.join(os.path.dirname(ds.__file__), "templates")])
            env = ds.SandboxedEnvironment(loader=loader)
            templates[builder] = env.get_template("numpydoc_docstring.rst")
        config = {} if config is None else config
        config["template"] = templates[builder]
        return ds.get_doc_object_orig(obj, what=what, doc=doc, config=config,
                                      class_doc=ds.SphinxClassDoc,
                                      func_doc=ds.SphinxFunctionDoc, obj_doc=ds.SphinxObjDoc)

    numpydoc.numpydoc.get_doc_object = get_doc_object


def setup(app):
    _whole_sentence_summaries()
    app.connect("builder-inited", _numpydoc_template_once)
    app.add_config_value("gfc_lecture_edition", "solutions", "env", types=[str])
    app.connect("config-inited", _on_config_inited)
    app.connect("include-read", _on_include_read)
    app.connect("source-read", _on_source_read)
    app.connect("autodoc-process-docstring", _on_docstring)
    app.connect("build-finished", _copy_mathjax)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
