"""The habits of a well-kept package: one version, a licence, type information, public APIs only, no machine paths."""

import ast
import importlib.metadata
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import mrdesign

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "mrdesign"
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_the_version_is_defined_once_in_the_package():
    project = PYPROJECT["project"]
    assert "version" not in project and "version" in project["dynamic"]
    assert PYPROJECT["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "mrdesign.__version__"}
    assert re.fullmatch(r"\d+\.\d+\.\d+", mrdesign.__version__)
    assert importlib.metadata.version("mrdesign") == mrdesign.__version__  # what pip installed says the same


def test_the_changelog_has_the_current_version():
    assert f"## {mrdesign.__version__}" in (ROOT / "CHANGELOG.md").read_text()


def test_licence_file_matches_the_metadata():
    assert PYPROJECT["project"]["license"] == {"text": "MIT"}
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License") and "the mrdesign developers" in text


def test_the_package_ships_its_type_information():
    assert (PACKAGE / "py.typed").is_file()
    assert "py.typed" in PYPROJECT["tool"]["setuptools"]["package-data"]["mrdesign"]


def test_no_private_keyword_arguments_in_calls():
    """A keyword starting with ``_`` is a library's private interface (scikit-fem's ``MeshTri(..., _subdomains=)``
    was one): the package calls public APIs only."""
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.keyword) and node.arg and node.arg.startswith("_"):
                found.append(f"{path.relative_to(ROOT)}:{node.lineno}: {node.arg}=")
    assert not found, "\n".join(found)


def _tracked_text_files():
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    names = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    for name in filter(None, names.decode().split("\0")):
        path = ROOT / name
        if path.is_file() and not path.is_symlink():
            data = path.read_bytes()
            if b"\0" not in data[:8192]:
                yield name, data.decode("utf-8", errors="replace")


def test_no_path_of_a_developer_machine_in_the_repository():
    pattern = re.compile(r"(?<![\w.])(/work/|/home/|/Users/|[A-Z]:\\Users\\)")
    found = [
        f"{name}:{text.count(chr(10), 0, m.start()) + 1}: {m.group(0)}"
        for name, text in _tracked_text_files()
        if name != Path(__file__).relative_to(ROOT).as_posix()
        for m in pattern.finditer(text)
    ]
    assert not found, "\n".join(found)
