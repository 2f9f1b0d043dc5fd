"""The documentation: the code in its pages runs, and the site builds with warnings as errors.

Every fenced block whose info string starts with ``python`` in ``docs/**/*.md`` and ``README.md`` is executed,
the blocks of one page in order in one namespace (as a reader would run them), in a fresh temporary folder.
A block marked ``python no-run`` is shown but not run (for code that needs a long run or another machine).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
FENCE = re.compile(r"^(?P<indent>[ \t]*)```(?P<info>[^\n`]*)\n(?P<code>.*?)^(?P=indent)```[ \t]*$", re.M | re.S)


def code_blocks(text: str) -> list[tuple[int, str, str]]:
    """The fenced code blocks of a Markdown text: (line of the opening fence, info string, dedented code)."""
    return [
        (text.count("\n", 0, m.start()) + 1, m["info"].strip(), textwrap.dedent(m["code"]))
        for m in FENCE.finditer(text)
    ]


def runnable(info: str) -> bool:
    """Whether a block with this info string runs as a test: ``python`` without ``no-run``."""
    words = info.split()
    return bool(words) and words[0] == "python" and "no-run" not in words[1:]


def pages() -> list[Path]:
    """The Markdown pages whose code must run: the docs' own pages (not the linked results) and the README."""
    own = [p for p in sorted(DOCS.rglob("*.md")) if "results" not in p.relative_to(DOCS).parts and not p.is_symlink()]
    return [*own, ROOT / "README.md"]


PAGES_WITH_CODE = [p for p in pages() if any(runnable(info) for _, info, _ in code_blocks(p.read_text("utf-8")))]


def test_the_block_finder_runs_python_skips_no_run_and_other_languages():
    text = (
        "intro\n```python\nx = 1\n```\n\n```python no-run\nraise SystemExit\n```\n"
        "```bash\nexit 1\n```\n- a list item\n\n    ```python\n    y = x + 1\n    ```\n"
    )
    blocks = code_blocks(text)
    assert [(line, info) for line, info, _ in blocks] == [
        (2, "python"),
        (6, "python no-run"),
        (9, "bash"),
        (14, "python"),
    ]
    assert [code for _, info, code in blocks if runnable(info)] == ["x = 1\n", "y = x + 1\n"]


def test_every_tutorial_has_code_that_runs():
    tutorials = sorted((DOCS / "tutorials").glob("*.md"))
    assert tutorials, "no tutorial pages"
    assert set(tutorials) <= set(PAGES_WITH_CODE), "a tutorial without a runnable python block"
    assert DOCS / "getting-started.md" in PAGES_WITH_CODE


@pytest.mark.parametrize("page", PAGES_WITH_CODE, ids=lambda p: str(p.relative_to(ROOT)))
def test_page_code_runs(page, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": "__docs__"}
    ran = 0
    for line, info, code in code_blocks(page.read_text("utf-8")):
        if runnable(info):
            exec(compile(code, f"{page.relative_to(ROOT)}:{line + 1}", "exec"), namespace)  # noqa: S102
            ran += 1
    assert ran >= 1, f"{page}: no runnable python block ran"
    assert set(namespace) - {"__name__", "__builtins__"}, "the page's code defined nothing"


def test_site_builds_with_warnings_as_errors(tmp_path):
    for module in ("mkdocs", "mkdocstrings", "mkdocstrings_handlers.python", "material"):
        pytest.importorskip(module, reason='the docs extra is not installed (pip install ".[docs]")')
    site = tmp_path / "site"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "mkdocs",
            "build",
            "--strict",
            "--config-file",
            str(ROOT / "mkdocs.yml"),
            "--site-dir",
            str(site),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    for page in ("index.html", "tutorials/chain/index.html", "theory/bouc-wen/index.html", "api/damper/index.html"):
        assert (site / page).is_file(), page
    # the API reference is generated from the docstrings, not left empty
    api = (site / "api" / "damper" / "index.html").read_text("utf-8")
    assert "force_velocity_map" in api and "Bouc" in api
    _check_the_built_site_reads_clean(site)


RAW_ROLE = re.compile(r":(?:class|func|mod|data|meth|attr|exc|obj):")
PRIVATE_NAME = re.compile(r"(?<![\w.])_[A-Z][A-Z0-9_]+\b")  # a module's private constant, e.g. _GAS_PRESSURE


def _page_text(path: Path) -> str:
    """The visible text of a built page (tags dropped, entities decoded)."""
    import html

    return html.unescape(re.sub(r"<[^>]+>", "", path.read_text("utf-8")))


def _check_the_built_site_reads_clean(site: Path):
    """No Sphinx role left raw and no private name (as a default or a value) on any page; the design-file page
    lists every key the readers accept."""
    from test_design_reference import accepted_keys

    faults = []
    for page in sorted(site.rglob("*.html")):
        text = _page_text(page)
        for pattern in (RAW_ROLE, PRIVATE_NAME):
            faults += [f"{page.relative_to(site)}: {m.group()}" for m in pattern.finditer(text)]
    assert not faults, "\n".join(sorted(set(faults))[:40])
    reference = _page_text(site / "design-file" / "index.html")
    for section, key in sorted(accepted_keys()):
        assert f"[{section}]" in reference and key in reference, (section, key)


def test_the_site_checks_catch_raw_roles_and_private_names():
    text = "see :class:`Hydraulics`; gas_pressure_Pa: float = _RD1005_GAS_PRESSURE; i_MAX, TEST_VELOCITY, a._B"
    assert [m.group() for m in RAW_ROLE.finditer(text)] == [":class:"]
    assert [m.group() for m in PRIVATE_NAME.finditer(text)] == ["_RD1005_GAS_PRESSURE"]


def test_docstrings_use_markdown_not_sphinx_roles():
    """mkdocstrings renders the docstrings as Markdown: a Sphinx role (``:class:`X```) would show as raw text."""
    role = re.compile(r":(?:py:)?(?:class|func|mod|data|meth|attr|exc|obj|const):`")
    found = [
        f"{path.relative_to(ROOT)}:{n}"
        for path in sorted((ROOT / "src").rglob("*.py"))
        for n, line in enumerate(path.read_text("utf-8").splitlines(), 1)
        if role.search(line)
    ]
    assert not found, "\n".join(found)
