"""The guard in front of gmsh's .geo reader: a model file from someone else is data, never code.

A ``.geo`` file is a script in gmsh's language, which can run shell commands (``SystemCall``), write and create
files (``Printf > file``, ``CreateDir``, ``Save``), read others (``Include``, ``Merge``), end the process (``Exit``),
loop forever (``For``, ``While``, macros) and retune gmsh for whoever reads it next (``Mesh.*``, ``General.*``).
`scan_geo` reads the script statement by statement (statements end with ``;`` outside braces, strings and
comments, as in gmsh's grammar) and accepts only what draws a 2-D model:

- ``SetFactory("OpenCASCADE")`` or ``SetFactory("Built-in")``;
- ``Point``, ``Line``, ``Circle``, ``Ellipse``, ``Spline``, ``BSpline``, ``Bezier``, ``Curve Loop``, ``Line Loop``,
  ``Plane Surface``, ``Surface``, ``Rectangle``, ``Disk`` definitions and ``Physical Point|Curve|Line|Surface``
  groups (named by a plain string);
- OpenCASCADE's ``BooleanFragments``, ``BooleanUnion``, ``BooleanDifference``, ``BooleanIntersection`` and the
  transforms ``Translate``, ``Rotate``, ``Dilate``, ``Symmetry``, ``Duplicata``, ``Coherence``;
- point mesh sizes (``MeshSize{...} = h``, ``Characteristic Length{...} = h``), which mrdesign ignores: it meshes
  with its own size rules;
- plain variables and lists: ``x = <arithmetic>``, ``air() = Surface{:}``, ``air() -= {1:16}``, with numbers,
  the variables already defined, gmsh's arithmetic functions, entity lists, ``In BoundingBox`` and ``new*``;
- comments.

Anything else is refused with an `InputError` naming the file, the line and the
statement: commands, file statements, includes, exit, loops, conditionals, macros, options, prints, mesh
settings, strings outside a name. The scan runs before any gmsh work; the accepted script is then read by gmsh in
an isolated subprocess (`mrdesign.magnetics.cad_import`), so a statement this scan let through still could
not end, hang or retune the calling process, nor write by a relative path outside an empty temporary folder.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path
from typing import NoReturn

from ..errors import InputError
from ..integrity import StrPath

MAX_BYTES = 2_000_000
"""Largest .geo file read [bytes]: a drawn 2-D piston is a few kB."""

_ENTITY = r"(?:Point|Line|Circle|Ellipse|Spline|BSpline|Bezier|Curve\s+Loop|Line\s+Loop|Plane\s+Surface|Surface|Rectangle|Disk)"
_PHYSICAL = r"Physical\s+(?:Point|Curve|Line|Surface)"
_BOOLEAN = r"(?:BooleanFragments|BooleanUnion|BooleanDifference|BooleanIntersection)"
_TRANSFORM = r"(?:Translate|Rotate|Dilate|Symmetry)"

FUNCTIONS = {
    "Sqrt", "Sin", "Cos", "Tan", "Asin", "Acos", "Atan", "Atan2", "Sinh", "Cosh", "Tanh", "Exp", "Log", "Log10",
    "Fabs", "Abs", "Floor", "Ceil", "Round", "Fmod", "Modulo", "Hypot", "Min", "Max", "Pi", "Rand",
}  # fmt: skip
"""gmsh's arithmetic functions and constants, accepted in expressions."""

_WORDS = {
    "Point", "Curve", "Line", "Surface", "In", "BoundingBox", "Delete", "Duplicata",
    "newp", "newl", "newc", "newll", "newcl", "news", "newsl", "newreg",
}  # fmt: skip
"""Entity-list words accepted in expressions (``Surface{:}``, ``Surface In BoundingBox{...}``, ``newp``)."""

_REFUSED = {
    "SystemCall": "runs a shell command",
    "NonBlockingSystemCall": "runs a shell command",
    "Shell": "runs a shell command",
    "Include": "reads another file",
    "Merge": "reads another file",
    "MergeWithBoundingBox": "reads another file",
    "ShapeFromFile": "reads another file",
    "Save": "writes a file",
    "Printf": "prints or writes a file",
    "Print": "prints or writes a file",
    "Sprintf": "formats text",
    "CreateDir": "creates a folder",
    "Delete": "deletes entities or files",
    "Exit": "ends the process",
    "Abort": "ends the process",
    "Error": "stops reading with a message",
    "Warning": "prints a message",
    "For": "is a loop",
    "EndFor": "is a loop",
    "While": "is a loop",
    "If": "is a conditional",
    "ElseIf": "is a conditional",
    "Else": "is a conditional",
    "EndIf": "is a conditional",
    "Macro": "is a macro",
    "Function": "is a macro",
    "Call": "calls a macro",
    "Return": "is part of a macro",
    "Sleep": "waits",
    "OnelabRun": "runs a program",
    "Field": "sets a mesh-size field",
    "Mesh": "meshes or sets a mesh option",
    "General": "sets a gmsh option",
    "Geometry": "sets a gmsh option",
    "Solver": "sets a gmsh option",
    "PostProcessing": "sets a gmsh option",
    "View": "is a post-processing view",
    "Plugin": "runs a plugin",
}
"""Statements refused by name, with why (anything not on the accepted list is refused too)."""

_TOKEN = re.compile(
    r"\s*(?:(?P<number>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)|(?P<name>[A-Za-z_]\w*)|(?P<string>\"[^\"]*\")"
    r"|(?P<op>[-+*/^%(){}\[\],:#<>=!&|?~.]))"
)


def scan_geo(path: StrPath, raw: bytes | None = None) -> int:
    """Refuse a .geo file unless it only draws a model (module docstring for what is accepted).

    Parameters
    ----------
    path : str or Path
        The .geo file.
    raw : bytes, optional
        Its contents, if already read (the bytes scanned are then the bytes that gmsh gets).

    Returns
    -------
    int
        The number of statements accepted.

    Raises
    ------
    InputError
        Naming the file, the line (``field``) and the statement refused; or the file is not UTF-8 text, or
        larger than `MAX_BYTES`.
    """
    path = Path(path)
    raw = path.read_bytes() if raw is None else raw
    if len(raw) > MAX_BYTES:
        raise InputError(f"a .geo model must be at most {MAX_BYTES} bytes, got {len(raw)}", source=str(path))
    if b"\0" in raw:
        raise InputError("is not a text file (a gmsh .geo script is UTF-8 text)", source=str(path))
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(
            f"is not UTF-8 text (byte {exc.start}); a gmsh .geo script is text", source=str(path)
        ) from None
    variables: set[str] = set()
    count = 0
    for line, statement in _statements(text, path):
        if statement:
            _check_statement(statement, variables, path, line)
            count += 1
    if not count:
        raise InputError("is empty: a .geo model draws the r-z half plane as named surfaces", source=str(path))
    return count


def _fail(path: Path, line: int, statement: str, why: str) -> NoReturn:
    shown = " ".join(statement.split())
    shown = shown if len(shown) <= 80 else shown[:77] + "..."
    raise InputError(
        f"{shown!r} {why}; a model file may only draw geometry (no commands, files, includes, exit, loops, "
        "macros, options or prints; see the README, 'Pistons from CAD')",
        source=str(path),
        field=f"line {line}",
    )


def _statements(text: str, path: Path) -> Iterator[tuple[int, str]]:
    """(line number, text) of each statement: split at ``;`` outside braces, brackets, strings and comments."""
    depth, line, i = 0, 1, 0
    start_line: int | None = None
    chars: list[str] = []
    while i < len(text):
        c = text[i]
        if text.startswith("//", i):
            end = text.find("\n", i)
            i = len(text) if end < 0 else end
            continue
        if text.startswith("/*", i):
            end = text.find("*/", i + 2)
            if end < 0:
                _fail(path, line, text[i : i + 40], "opens a comment that is never closed")
            line += text.count("\n", i, end)
            chars.append(" ")
            i = end + 2
            continue
        if c == '"':
            end = text.find('"', i + 1)
            if end < 0 or "\n" in text[i:end]:
                _fail(path, line, text[i : i + 40], "opens a string that is not closed on its line")
            if start_line is None:
                start_line = line
            chars.append(text[i : end + 1])
            i = end + 1
            continue
        if c == "\n":
            line += 1
        if not c.isspace() and start_line is None:
            start_line = line
        if c in "{([":
            depth += 1
        elif c in "})]":
            depth -= 1
            if depth < 0:
                _fail(path, line, "".join(chars) + c, "closes a bracket that was not opened")
        if c == ";" and depth == 0:
            yield start_line or line, "".join(chars).strip()
            chars, start_line = [], None
        else:
            chars.append(c)
            # a Boolean operation or transform without assignment ends at its last brace (gmsh's grammar)
            if c == "}" and depth == 0 and re.match(rf"\s*(?:{_BOOLEAN}|{_TRANSFORM})\b", "".join(chars)):
                gap = re.match(r"(?:\s|//[^\n]*|/\*.*?\*/)*(.?)", text[i + 1 :], re.S)  # matches always
                after = gap.group(1) if gap else ""
                if after not in ("{", ";"):
                    yield start_line or line, "".join(chars).strip()
                    chars, start_line = [], None
        i += 1
    rest = "".join(chars).strip()
    if rest:
        _fail(path, start_line or line, rest, "is not a complete statement (each ends with ';')")


def _check_statement(statement: str, variables: set[str], path: Path, line: int) -> None:
    head = re.match(r"[A-Za-z_]\w*", statement)
    word = head.group(0) if head else ""
    if word in _REFUSED:
        _fail(path, line, statement, _REFUSED[word])
    s = statement
    if re.fullmatch(r'SetFactory\s*\(\s*"(OpenCASCADE|Built-in)"\s*\)', s):
        return
    if m := re.fullmatch(rf"{_ENTITY}\s*\((?P<id>[^=]*)\)\s*=\s*(?P<rhs>.*)", s, re.S):
        _check_expression(m["id"], variables, path, line, s)
        _check_expression(m["rhs"], variables, path, line, s)
        return
    if m := re.fullmatch(
        rf'{_PHYSICAL}\s*\((?P<id>\s*(?:"[\w .+-]*"\s*(?:,[^=]*)?|[^="]*))\)\s*[-+]?=\s*(?P<rhs>.*)', s, re.S
    ):
        ident = re.sub(r'^\s*"[\w .+-]*"', "0", m["id"])
        _check_expression(ident, variables, path, line, s)
        _check_expression(m["rhs"], variables, path, line, s)
        return
    body = r"(?P<rhs>.*)"
    if m := re.fullmatch(
        rf"(?:(?P<lhs>[A-Za-z_]\w*)\s*(?:\(\s*\)|\[\s*\])?\s*=\s*)?(?:{_BOOLEAN}|{_TRANSFORM})\s*{body}", s, re.S
    ):
        if m["lhs"]:
            _check_name(m["lhs"], path, line, s)
            variables.add(m["lhs"])
        _check_expression(m["rhs"], variables, path, line, s, allow_statements=True)
        return
    if re.fullmatch(r"Coherence", s):
        return
    if m := re.fullmatch(r"(?:MeshSize|Characteristic\s+Length)\s*\{(?P<ids>.*)\}\s*=\s*(?P<rhs>.*)", s, re.S):
        _check_expression(m["ids"], variables, path, line, s)  # point sizes: mrdesign meshes with its own
        _check_expression(m["rhs"], variables, path, line, s)
        return
    if m := re.fullmatch(
        r"(?P<lhs>[A-Za-z_]\w*)\s*(?P<list>\(\s*\)|\[\s*\])?\s*(?P<op>[-+*/]?=)\s*(?P<rhs>.*)", s, re.S
    ):
        _check_name(m["lhs"], path, line, s)
        if m["op"] != "=" and m["lhs"] not in variables and not (m["list"] and m["op"] == "+="):
            _fail(path, line, s, f"changes {m['lhs']!r} before it is defined")
        _check_expression(m["rhs"], variables, path, line, s)
        variables.add(m["lhs"])
        return
    if re.match(r"[A-Za-z_]\w*\s*\.", s):
        _fail(path, line, s, "sets a gmsh option")
    _fail(path, line, s, "is not a geometry statement mrdesign reads")


def _check_name(name: str, path: Path, line: int, statement: str) -> None:
    if name in _REFUSED or name in FUNCTIONS or name in _WORDS:
        _fail(path, line, statement, f"uses the reserved word {name!r} as a variable")


def _check_expression(
    text: str, variables: set[str], path: Path, line: int, statement: str, allow_statements: bool = False
) -> None:
    """Numbers, operators, known variables, functions and entity-list words; ``Delete;`` and nested ``;`` only
    inside the bodies of Boolean operations and transforms."""
    if allow_statements:
        text = re.sub(r"\bDelete\s*;", " ", text)
        text = text.replace(";", ",")
    pos = 0
    previous: tuple[str, str | None] | None = None
    while pos < len(text):
        if text[pos:].strip() == "":
            break
        m = _TOKEN.match(text, pos)
        if not m:
            _fail(path, line, statement, f"has a character gmsh's arithmetic does not take: {text[pos:].strip()[:1]!r}")
        pos = m.end()
        if m["string"] is not None:
            _fail(path, line, statement, "has a string where a number or list is expected")
        if m["op"] == "." and previous is not None and previous[0] == "name":
            _fail(path, line, statement, f"reads the gmsh option or field {previous[1]}.…")
        if m["op"] in ("~", "?", "&", "|", "!", "<", ">", "="):
            _fail(path, line, statement, f"has the operator {m['op']!r}, which mrdesign does not read in a model")
        if m["name"] is not None:
            name = m["name"]
            if name in _REFUSED and not (allow_statements and name == "Delete"):
                _fail(path, line, statement, _REFUSED[name])
            if allow_statements and re.fullmatch(rf"{_TRANSFORM}|{_BOOLEAN}", name):
                pass
            elif name not in variables and name not in FUNCTIONS and name not in _WORDS:
                _fail(
                    path,
                    line,
                    statement,
                    f"uses {name!r}, which is neither a variable defined before nor an arithmetic function",
                )
        previous = ("name", m["name"]) if m["name"] else ("op", m["op"] or m["number"])
