"""Cost of reading a CAD model safely (issue 21): the scan of the .geo and the isolated child process, per load of
the shipped CAD piston (geometry/bridge-cad.geo) read for the first time in a process, against the same read in this process without isolation (what
mrdesign did before: gmsh reading the script here and meshing it coarsely for the survey). Prints figures.

    python benchmarks/cad_load.py [--repeat 7]

Each figure is the median of ``--repeat`` loads [ms]; the last lines put them beside one steady FEM solve of
the same design, the work a load precedes.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from mrdesign.magnetics import cad_import
from mrdesign.magnetics.cad_import import read_model
from mrdesign.magnetics.geo_scan import scan_geo
from mrdesign.magnetics.geometry import load_piston
from mrdesign.magnetics.mesh import gmsh_session
from mrdesign.magnetics.piston import PistonModel

DESIGNS = Path(__file__).resolve().parents[1] / "src" / "mrdesign" / "data" / "designs"
GEO = DESIGNS / "bridge-cad.geo"


def _cold_read():
    cad_import._READ.clear()  # as for a file not read before in this process
    read_model(GEO)


def _cold_load():
    cad_import._READ.clear()
    load_piston(DESIGNS / "bridge-cad.toml")


def _in_process():
    with gmsh_session() as gmsh:
        gmsh.merge(str(GEO))
        gmsh.model.mesh.generate(2)


def _median_ms(function, repeat):
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        times.append(1e3 * (time.perf_counter() - start))
    return statistics.median(times)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args(argv)
    read_model(GEO)  # warm the file cache and the interpreter's imports
    scan = _median_ms(lambda: scan_geo(GEO), args.repeat)
    isolated = _median_ms(_cold_read, args.repeat)
    direct = _median_ms(_in_process, args.repeat)
    design = _median_ms(_cold_load, args.repeat)
    again = _median_ms(lambda: load_piston(DESIGNS / "bridge-cad.toml"), args.repeat)
    piston = load_piston(DESIGNS / "bridge-cad.toml")
    solve = _median_ms(lambda: PistonModel(piston).solve(1.0, error_estimate=False), max(1, args.repeat // 3))
    print(f"bridge-cad.geo, median of {args.repeat} [ms]")
    print(f"  scan of the .geo                          {scan:8.1f}")
    print(f"  isolated read (scan + child process)      {isolated:8.1f}")
    print(f"  same read in this process (no isolation)  {direct:8.1f}")
    print(f"  isolation costs per load                  {isolated - direct:8.1f}")
    print(f"  whole design load (load_piston), first    {design:8.1f}")
    print(f"  the same design loaded again (memo)       {again:8.1f}")
    print(f"  one FEM solve at 1 A (mesh + Newton)      {solve:8.1f}")


if __name__ == "__main__":
    main()
