"""The documentation site (mkdocs.yml, docs/) and the README that points into it, checked without
building the site (CI's `mkdocs build --strict` does that, in its own venv): the nav and the pages
agree, the README's links resolve, its Python examples run and print what it says, and it stays
the short page a newcomer reads. Each test's docstring names the bug it catches."""

import os
import re
import subprocess
import sys

from conftest import ROOT

DOCS = ROOT / "docs"
README = (ROOT / "README.md").read_text()
MKDOCS = (ROOT / "mkdocs.yml").read_text()


def nav_pages() -> list[str]:
    """The pages of mkdocs.yml's nav, relative to docs/ (each nav entry's ``page.md``, after an
    optional ``Title:``)."""
    nav = MKDOCS.split("\nnav:\n", 1)[1]
    return re.findall(r"^\s*-\s+(?:[^:\n]+:\s+)?([\w./-]+\.md)\s*$", nav, re.M)


def relative_links(markdown: str) -> list[str]:
    """The targets of the page's links and images that are files of the repository (no scheme, no
    bare anchor), without their #fragment."""
    targets = re.findall(r"\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)", markdown)
    return [t.split("#")[0] for t in targets if not re.match(r"[a-z]+:|#", t)]


def test_every_page_is_in_the_nav_and_every_nav_page_exists():
    """Bug caught: a page added under docs/ but not to the nav (the site builds, with a warning
    --strict only reports as "not included", and no reader finds the page), or a nav entry whose
    page was renamed or deleted."""
    nav = nav_pages()
    assert len(nav) == len(set(nav)), "a page is twice in the nav"
    pages = {p.relative_to(DOCS).as_posix() for p in DOCS.rglob("*.md")}
    assert pages - set(nav) == set(), "pages missing from mkdocs.yml's nav"
    assert set(nav) - pages == set(), "nav entries without a page"


def test_the_readme_links_resolve():
    """Bug caught: a README link or image into docs/ (or examples/) left pointing at a page that
    moved or was renamed; GitHub renders the README, not the site, so mkdocs never checks it."""
    links = relative_links(README)
    assert links, "no relative links found: the pattern no longer matches the README"
    broken = [t for t in links if not (ROOT / t).exists()]
    assert broken == []


def test_the_readme_maps_every_page_of_the_site():
    """Bug caught: a top-level docs page missing from the README's map of the docs, so a newcomer
    on GitHub never learns it exists."""
    linked = {t for t in relative_links(README) if t.startswith("docs/")}
    top = {f"docs/{p.name}" for p in DOCS.glob("*.md") if p.name != "index.md"}
    assert top - linked == set()


def test_the_readme_is_short():
    """Bug caught: the README growing back into a lab notebook (it was 1184 lines, issue 20): new
    material belongs on a page of the site, measurements on a dated page under docs/measurements/."""
    assert len(README.splitlines()) <= 200


def test_the_readme_lists_every_subcommand_once():
    """Bug caught: a subcommand added to the CLI without its one line in the README (or a line left
    for one that was removed or renamed)."""
    from bat_opt.cli import build_parser

    sub = next(a for a in build_parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    section = README.split("## Commands", 1)[1].split("\n## ", 1)[0]
    listed = re.findall(r"^- `bat-opt (\S+)", section, re.M)
    assert sorted(listed) == sorted(sub.choices)


def _run_python(code: str, cwd) -> str:
    out = subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True,
                         env={**os.environ, "MPLBACKEND": "Agg"}, timeout=300)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_the_readme_python_example_runs_and_prints_what_it_says(tmp_path):
    """The README's Python example, run as a user would (a fresh interpreter in a directory holding
    the README's ball.toml), prints exactly the output block below it. Bug caught: an example on
    a name `bat_opt` no longer exports, a changed signature or field, or a printed result that
    drifted from what the README promises."""
    ball = re.search(r"`ball\.toml`:\n\n```toml\n(.*?)```", README, re.S).group(1)
    assert len(ball.strip().splitlines()) <= 12, "the README's problem file is meant to be short"
    (tmp_path / "ball.toml").write_text(ball)
    m = re.search(r"## From Python\n\n```python\n(.*?)```\n\n```\n(.*?)```", README, re.S)
    code, expected = m.group(1), m.group(2)
    assert "import bat_opt\n" in code and "bat_opt.planners" not in code, "the public API only"
    assert _run_python(code, tmp_path) == expected


def test_the_api_page_example_runs(tmp_path):
    """Bug caught: the API reference's opening example calling something that is not (or no longer)
    the public API."""
    code = re.search(r"```python\n(.*?)```", (DOCS / "api.md").read_text(), re.S).group(1)
    assert _run_python(code, tmp_path).startswith("ok ")


def test_the_docstring_hook_reports_what_mkdocstrings_would_drop(tmp_path, monkeypatch):
    """mkdocs_hooks.undocumented (which makes `mkdocs build --strict` fail) on a small package.
    Bug caught: the hook missing an exported function or a public method without a docstring
    (mkdocstrings would then leave it off the API page silently), or flagging a private one or an
    attribute. Needs the docs extra (griffe); skipped without it, as in the test venv."""
    import pytest

    pytest.importorskip("griffe")
    monkeypatch.syspath_prepend(str(ROOT))
    import mkdocs_hooks

    pkg = tmp_path / "pkgx"
    pkg.mkdir()
    (pkg / "__init__.py").write_text('"""A package."""\nfrom pkgx.a import C, f, g\n__all__ = ["C", "f"]\n')
    (pkg / "a.py").write_text('"""A module."""\n\ndef f():\n    pass\n\ndef g():\n    pass\n\n'
                              'class C:\n    """A class."""\n    x: int = 1\n\n    def m(self):\n'
                              '        pass\n\n    def _p(self):\n        pass\n')
    obj = mkdocs_hooks._load("pkgx", tmp_path, {})
    assert sorted(mkdocs_hooks.undocumented(obj)) == ["pkgx.a.C.m", "pkgx.f"]


def test_the_site_builds_strictly(tmp_path):
    """`mkdocs build --strict` as CI runs it, when the docs extra is installed (skipped otherwise).
    Bug caught: a broken link or anchor between pages, a page outside the nav, or a public object
    of the API page without a docstring, found before CI's docs step."""
    import pytest

    pytest.importorskip("mkdocs")
    out = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--quiet", "--site-dir",
                          str(tmp_path / "site")], cwd=ROOT, capture_output=True, text=True,
                         env={**os.environ, "NO_MKDOCS_2_WARNING": "1"}, timeout=300)
    assert out.returncode == 0, out.stderr


def test_comment_docstrings_document_fields_from_their_hash_colon_comments(tmp_path, monkeypatch):
    """mkdocs_hooks.CommentDocstrings, the griffe extension the API page loads. Bug caught: the
    fields of Plan, Problem and the planners' options (documented by ``#:`` comments, on the line
    or above it) rendered as bare names, or a plain ``#`` comment taken for documentation. Needs
    the docs extra (griffe); skipped without it."""
    import pytest

    griffe = pytest.importorskip("griffe")
    monkeypatch.syspath_prepend(str(ROOT))
    import mkdocs_hooks

    (tmp_path / "modx.py").write_text('"""A module."""\n\nclass O:\n    """Options."""\n\n'
                                      '    a: int = 1   #: the first [m]\n    #: the second,\n'
                                      '    #: on two lines\n    b: int = 2\n    c: int = 3   # not this\n')
    mod = griffe.load("modx", search_paths=[str(tmp_path)],
                      extensions=griffe.load_extensions(mkdocs_hooks.CommentDocstrings))
    docs = {n: (a.docstring.value if a.docstring else None) for n, a in mod["O"].members.items()}
    assert docs == {"a": "the first [m]", "b": "the second,\non two lines", "c": None}


def test_the_cli_synopsis_matches_the_parser():
    """The synopsis at the top of docs/cli.md against each subcommand's argparse options, with
    [PLANNING] standing for the block of planning flags it lists once. Bug caught: a documented flag
    the CLI does not take (renamed or removed), a flag added to a subcommand without its place in
    the synopsis, or a planning subcommand without the whole planning block. Allowed to be left
    out: the model options poses accepts only to refuse them (the page says so)."""
    from bat_opt.cli import build_parser

    sub = next(a for a in build_parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    synopsis = (DOCS / "cli.md").read_text().split("```")[1]
    commands, planning = synopsis.split("PLANNING,", 1)
    planning_flags = set(re.findall(r"--[\w-]+", planning))
    assert len(planning_flags) >= 12
    blocks = {}
    for b in re.split(r"\n(?=bat-opt )", commands.strip()):
        flags = set(re.findall(r"--[\w-]+", b))
        blocks[b.split()[1]] = flags | planning_flags if "[PLANNING]" in b else flags
    assert set(blocks) == set(sub.choices)
    omitted = {"poses": {"--impact", "--energy", "--brake", "--selection", "--swing-model"}}
    for name, documented in blocks.items():
        real = {o for a in sub.choices[name]._actions for o in a.option_strings if o.startswith("--")} - {"--help"}
        assert documented - real == set(), f"{name}: documented but not an option"
        assert real - documented - omitted.get(name, set()) == set(), f"{name}: an option missing from the synopsis"
