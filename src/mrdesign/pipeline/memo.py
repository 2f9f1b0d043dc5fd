"""The no-change check of ``mrdesign run`` without the numerical libraries.

A stage's key (`mrdesign.pipeline.run.stage_keys`) is a pure function of the bytes of the files the key
computation reads (the pipeline file, the design file, material curves and the files they name, a CAD model,
machine and gains files) and of the package's own code and data. Computing it parses the design and its
materials (pandas, SciPy, the FEM package), which costs more than a second of imports. So after a run
`record` keeps ``<out>/stage-keys.json``: the keys, with the SHA-256 of every such file and of the
package's source tree. `unchanged_run` checks those digests and the finished stages' ``stage.json``
keys with the standard library alone, and that every stage folder is whole (`finished_stage`: each file
with the checksum its manifest recorded); when all match, nothing would run, and the command can say so without
importing NumPy. Any difference (a file's contents, a file appearing or going, an edit of the package, another
version) makes it return None, and the full check decides.

Nothing here imports beyond the standard library.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path
from typing import Any

from .. import __version__
from ..integrity import file_sha256, set_problem

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ORDER = ("fem", "map", "fit", "machine", "report")
"""The stages of a pipeline run, in order; forcing one forces all after it."""

MEMO = "stage-keys.json"
"""Name of the record in the run's output folder."""

PACKAGE = Path(__file__).resolve().parents[1]


def file_digest(path) -> str | None:
    """SHA-256 (hex) of a file's contents, or None if it is not a readable file."""
    try:
        return file_sha256(path)
    except OSError:
        return None


def finished_stage(folder, stage: str):
    """``(record, None)`` for the folder of a finished ``stage`` that is whole as written: every file its manifest
    records present with its recorded checksum, and its ``stage.json`` a record of that stage; ``(None, what is
    wrong)`` for a damaged one (one line naming the file); ``(None, None)`` when there is no folder."""
    folder = Path(folder)
    if not folder.exists() and not folder.is_symlink():
        return None, None
    if not folder.is_dir():
        return None, "is not a folder"
    problem = set_problem(folder)
    if problem is None:
        try:
            record = json.loads((folder / "stage.json").read_text())
        except (OSError, ValueError):
            record = None
        if not (
            isinstance(record, dict)
            and record.get("stage") == stage
            and isinstance(record.get("key"), str)
            and isinstance(record.get("components", {}), dict)
        ):
            problem = "stage.json is not the record of this stage"
    if problem is None and stage == "report":
        html = folder.parent / "report.html"
        if not html.is_file():
            problem = "report.html is missing"
        elif record.get("report_html_sha256") != file_digest(html):
            problem = "report.html was changed after it was written (its checksum differs)"
    if problem is not None:
        return None, f"{folder.name}/ is damaged: {problem}"
    return record, None


def source_digest() -> str:
    """SHA-256 over the package's files (code and shipped data, ``__pycache__`` left out): names and bytes."""
    digest = hashlib.sha256()
    for path in sorted(p for p in PACKAGE.rglob("*") if p.is_file() and "__pycache__" not in p.parts):
        digest.update(path.relative_to(PACKAGE).as_posix().encode())
        digest.update(hashlib.sha256(path.read_bytes()).digest())
    return digest.hexdigest()


def default_out(pipeline_path, data: dict) -> Path:
    """``out/<name>`` of a pipeline file (its ``name``, else its stem), relative to the working folder."""
    name = data.get("name", Path(pipeline_path).stem)
    return Path("out") / str(name)


def consulted_files(pipe) -> list:
    """Every file whose bytes the stage keys of ``pipe`` (a `mrdesign.pipeline.run.Pipeline`) depend on,
    beyond the package's own: the pipeline file, the local candidate of the design name and the design file,
    the material files and every file a material TOML names relative to itself, a CAD model, machine and gains
    files."""
    from ..damper.design import DamperDesign
    from .run import material_files

    files = [Path(pipe.path).resolve(), pipe.design_file]
    spec = tomllib.loads(Path(pipe.path).read_text()).get("design", {}).get("geometry")
    if isinstance(spec, str):
        files.append((Path(pipe.path).parent / spec).resolve())
    design = DamperDesign.from_toml(pipe.design_file)
    for file in material_files(pipe.design_file, design.piston).values():
        files.append(Path(file))
        if Path(file).suffix.lower() == ".toml":  # a fluid names its curves file
            for value in tomllib.loads(Path(file).read_text()).values():
                if isinstance(value, str) and (Path(file).parent / value).is_file():
                    files.append((Path(file).parent / value).resolve())
    model_file = getattr(design.piston, "model_file", None)  # a CAD piston's model
    if model_file:
        files.append(Path(model_file))
    files += [Path(pipe.settings["machine"][k]) for k in ("machine", "gains") if pipe.settings["machine"][k]]
    return list(dict.fromkeys(str(Path(f)) for f in files))


def record(pipe, out, keys: dict) -> Path:
    """Write ``<out>/stage-keys.json`` for a pipeline whose stages are now finished under ``keys``."""
    from ..io import write_json

    data = {
        "pipeline": str(Path(pipe.path).resolve()),
        "name": pipe.name,
        "version": __version__,
        "source": source_digest(),
        "stages": list(pipe.stages),
        "keys": {s: keys[s] for s in pipe.stages},
        "files": {f: file_digest(f) for f in consulted_files(pipe)},
    }
    return write_json(Path(out) / MEMO, data)


def unchanged_run(pipeline_path: str | Path, out: str | Path | None = None) -> tuple[Path, str, dict[str, Any]] | None:
    """(output folder, the run's name, recorded keys by stage) if a run of ``pipeline_path`` would compute nothing,
    else None.

    True only when the record of the last run matches: same pipeline file (path and bytes), the same bytes of
    every file it consulted, the same package source and version, every stage's finished folder holding the
    recorded key and whole as written (`finished_stage`), and ``report.html`` in place with its recorded
    checksum. Standard library only.
    """
    path = Path(pipeline_path).resolve()
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return None
    out = Path(out) if out is not None else default_out(path, data)
    try:
        memo = json.loads((out / MEMO).read_text())
        if memo["pipeline"] != str(path) or memo["version"] != __version__:
            return None
        if any(file_digest(f) != digest for f, digest in memo["files"].items()):
            return None
        if memo["source"] != source_digest():
            return None
        for stage in memo["stages"]:
            record, _ = finished_stage(out / stage, stage)  # a damaged stage: the full check says what and runs it
            if record is None or record["key"] != memo["keys"][stage]:
                return None
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
    return out, str(memo["name"]), {s: memo["keys"][s] for s in memo["stages"]}


__all__ = [
    "MEMO",
    "ORDER",
    "consulted_files",
    "file_digest",
    "finished_stage",
    "record",
    "source_digest",
    "unchanged_run",
]
