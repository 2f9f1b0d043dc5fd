"""Writes a parametric piston as a gmsh .geo file (OpenCASCADE kernel) with named physical surfaces, the
way a designer's CAD model would come: for the test that the CAD path and the parametric path agree."""


def write_geo(g, path):
    """Write ``g`` (a PistonGeometry) to ``path``; return its polygons by region name. The gap beyond the
    pole faces is one region ``gap_rest``; surfaces are found after the fragment by their bounding boxes."""
    polys = g.polygons()
    regions = {name: plist for name, plist in polys.items() if name != "fluid_gap"}
    poles = [poly for name, plist in regions.items() if name.startswith("pole_gap") for poly in plist]
    same_span = lambda a, b: abs(a[0][1] - b[0][1]) < 1e-12 and abs(a[2][1] - b[2][1]) < 1e-12  # noqa: E731
    regions["gap_rest"] = [poly for poly in polys["fluid_gap"] if not any(same_span(poly, q) for q in poles)]

    lines = ['SetFactory("OpenCASCADE");']
    count = {"point": 0, "curve": 0, "surface": 0}

    def new(kind):
        count[kind] += 1
        return count[kind]

    for plist in regions.values():
        for poly in plist:
            points = []
            for r, z in poly:
                points.append(new("point"))
                lines.append(f"Point({points[-1]}) = {{{r!r}, {z!r}, 0}};")
            curves = []
            for a, b in zip(points, points[1:] + points[:1]):
                curves.append(new("curve"))
                lines.append(f"Line({curves[-1]}) = {{{a}, {b}}};")
            loop = new("curve")
            lines.append(f"Curve Loop({loop}) = {{{', '.join(map(str, curves))}}};")
            lines.append(f"Plane Surface({new('surface')}) = {{{loop}}};")
    rf, zf = g.far_extent()
    outer = new("surface")
    lines.append(f"Rectangle({outer}) = {{0, {-zf!r}, 0, {rf!r}, {2 * zf!r}}};")
    lines.append(f"BooleanFragments{{ Surface{{{outer}}}; Delete; }}{{ Surface{{1:{outer - 1}}}; Delete; }}")
    lines.append("air() = Surface{:};")
    eps = 1e-6  # above OCC's tolerance, far below any part
    for name, plist in regions.items():
        for poly in plist:
            rs, zs = [q[0] for q in poly], [q[1] for q in poly]
            lines.append(
                f"{name}_() += Surface In BoundingBox{{{min(rs) - eps!r}, {min(zs) - eps!r}, -1, "
                f"{max(rs) + eps!r}, {max(zs) + eps!r}, 1}};"
            )
        lines.append(f'Physical Surface("{name}") = {{{name}_()}};')
        lines.append(f"air() -= {{{name}_()}};")
    lines.append('Physical Surface("air") = {air()};')
    with open(path, "w") as fh:
        fh.write("\n".join(lines) + "\n")
    return regions
