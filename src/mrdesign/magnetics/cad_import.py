"""Reading a CAD model file safely: in an isolated process, into a flattened model and a survey of its regions.

A model file comes from someone else, so it is data, never code. `read_model`

1. refuses a ``.geo`` script unless it only draws geometry (`mrdesign.magnetics.geo_scan.scan_geo`);
2. copies the file into an empty temporary folder and reads it there with gmsh in a child process
   (`mrdesign.magnetics.cad_worker`) under a CPU-time, memory and file-size limit and a wall-clock timeout,
   so that whatever the file holds cannot end or hang the calling process, change gmsh's options for it, or
   write by a relative path anywhere but that folder (it is no sandbox for absolute paths: keeping those out is
   the scan's job);
3. takes back only data: the flattened model (``.xao``: OpenCASCADE BREP with the named groups; gmsh's
   flattened ``.geo_unrolled`` for a built-in-kernel script), which the
   mesher reads instead of the original, and the survey of the named regions (bounding box, area, mean radius).

STEP/IGES/BREP files are healed and fragmented in the child (touching parts get shared edges; overlapping
parts are refused), the length unit comes from the file. Every failure of the reader is an
`InputError` naming the file (and the line, where gmsh gives one).
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from collections.abc import Mapping, Sequence
from typing import Any

from ..errors import InputError
from ..integrity import StrPath
from .geo_scan import scan_geo

TIMEOUT_S = 120.0
"""Wall-clock limit of one model read [s]; the CPU-time limit is the same."""
MEMORY_BYTES = 4 * 2**30
"""Address-space limit of the reading process [bytes]."""
_WORKER = Path(__file__).with_name("cad_worker.py")
_READ: dict[tuple[str, str, str], ReadModel] = {}
"""Models read in this process, by (SHA-256 of the file, suffix, points): at most 32, the oldest dropped first."""


@dataclass(frozen=True)
class Surface:
    """A named region of the model: bounding box (r0, r1, z0, z1) [m], area [m²] and the area-weighted mean
    radius (its centroid's r) [m]."""

    box: tuple[float, float, float, float]
    area: float
    mean_radius: float


@dataclass(frozen=True)
class ReadModel:
    """What reading a model gave: the flattened model (the bytes of an ``.xao`` file, or of a ``.geo_unrolled``
    for a built-in-kernel .geo), its named regions, and the wall time of the read [s]."""

    flat: bytes
    flat_suffix: str
    surfaces: dict[str, Surface]
    seconds: float


def read_model(
    path: StrPath, points: Mapping[str, Sequence[Sequence[float]]] | None = None, timeout_s: float = TIMEOUT_S
) -> ReadModel:
    """Read a .geo/.step/.stp/.iges/.igs/.brep model in an isolated process (module docstring).

    Parameters
    ----------
    path : str or Path
        The model file.
    points : dict, optional
        Region name → list of (r, z) points [m]: the faces of a STEP/IGES/BREP model that contain them get that
        name (for files without face or part labels).
    timeout_s : float
        Wall-clock and CPU-time limit [s].

    Returns
    -------
    ReadModel

    Raises
    ------
    InputError
        The file is refused by the scan, cannot be read, is not one connected domain of named surfaces, or the
        reader ran out of time or memory; naming the file and, where known, the line.
    """
    file = Path(path)
    start = time.perf_counter()
    content = file.read_bytes()
    key = (hashlib.sha256(content).hexdigest(), file.suffix.lower(), json.dumps(points or {}, sort_keys=True))
    if key in _READ:  # the same bytes read the same way give the same model: read once per process
        return _READ[key]
    if file.suffix.lower() == ".geo":
        scan_geo(file, content)
    with tempfile.TemporaryDirectory(prefix="mrdesign-cad-") as tmp:
        local = Path(tmp) / ("model" + file.suffix.lower())
        local.write_bytes(content)
        (Path(tmp) / "points.json").write_text(json.dumps(points or {}))
        env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "HOME": tmp, "TMPDIR": tmp}
        argv = [sys.executable, "-P", str(_WORKER), local.name, str(int(timeout_s) + 1), str(MEMORY_BYTES)]
        try:
            proc = subprocess.run(
                argv, cwd=tmp, env=env, stdin=subprocess.DEVNULL, capture_output=True, timeout=timeout_s
            )
        except subprocess.TimeoutExpired:
            raise InputError(
                f"reading the model took longer than {timeout_s:g} s and was stopped", source=str(file)
            ) from None
        result_file = Path(tmp) / "result.json"
        if proc.returncode != 0 or not result_file.is_file():
            tail = proc.stderr.decode(errors="replace").strip().splitlines()[-1:] or [f"exit {proc.returncode}"]
            stopped: dict[int, str] = {
                signal.SIGXCPU: "ran out of its CPU-time limit",
                signal.SIGKILL: "was killed (out of memory?)",
            }
            if proc.returncode < 0:
                why = stopped.get(-proc.returncode, f"crashed (signal {-proc.returncode})")
            else:
                why = f"failed ({tail[0][:200]})"
            raise InputError(f"the model reader {why}; is this a model file?", source=str(file))
        result: dict[str, Any] = json.loads(result_file.read_text())
        if not result["ok"]:
            message = result["error"].replace(f"'{local.name}'", file.name).replace(local.name, file.name)
            field = f"line {result['line']}" if result.get("line") else result.get("field")
            raise InputError(message, source=str(file), field=field)
        flat = (Path(tmp) / result["flat"]).read_bytes()
    surfaces = {}
    for name, s in result["surfaces"].items():
        r0, r1, z0, z1 = s["box"]
        surfaces[name] = Surface(box=(r0, r1, z0, z1), area=s["area"], mean_radius=s["mean_radius"])
    model = ReadModel(flat, Path(result["flat"]).suffix, surfaces, time.perf_counter() - start)
    if len(_READ) >= 32:
        _READ.pop(next(iter(_READ)))
    _READ[key] = model
    return model


def load_flat_model(model: ReadModel) -> None:
    """Load the flattened model into the current gmsh model (the mesher's; a data file, not the original)."""
    import gmsh

    with tempfile.TemporaryDirectory(prefix="mrdesign-flat-") as tmp:
        file = Path(tmp) / ("model.xao" if model.flat_suffix == ".xao" else "model.geo")
        file.write_bytes(model.flat)
        if file.suffix == ".geo":
            scan_geo(file)  # gmsh wrote it from an accepted model: plain geometry, checked all the same
        gmsh.merge(str(file))
