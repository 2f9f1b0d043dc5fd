"""Writes a parametric piston as a gmsh .geo file (OpenCASCADE kernel) with named physical surfaces, the
way a designer's CAD model would come: for the test that the CAD path and the parametric path agree."""



def write_geo(g, path):
    """Write ``g`` (a PistonGeometry) to ``path``; return its surfaces by name. The gap beyond the pole
    faces is one region ``gap_rest``; surfaces are found after the fragment by their bounding boxes."""
    polys = g.polygons()
    lines = ['SetFactory("OpenCASCADE");']
    p = l = s = 0
    named = {}
    for name, plist in polys.items():
        if name == "fluid_gap":
            continue
        for poly in plist:
            ids = []
            for r, z in poly:
                p += 1; lines.append(f"Point({p}) = {{{r!r}, {z!r}, 0}};"); ids.append(p)
            lids = []
            for a, b in zip(ids, ids[1:] + ids[:1]):
                l += 1; lines.append(f"Line({l}) = {{{a}, {b}}};"); lids.append(l)
            l += 1; lines.append(f"Curve Loop({l}) = {{{', '.join(map(str, lids))}}};")
            s += 1; lines.append(f"Plane Surface({s}) = {{{l}}};")
            named.setdefault(name, []).append((s, poly))
    # the gap outside the pole faces
    pole = [poly for n in named if n.startswith("pole_gap") for _, poly in named[n]]
    for poly in polys["fluid_gap"]:
        if any(abs(poly[0][1] - q[0][1]) < 1e-12 and abs(poly[2][1] - q[2][1]) < 1e-12 for q in pole):
            continue
        ids = []
        for r, z in poly:
            p += 1; lines.append(f"Point({p}) = {{{r!r}, {z!r}, 0}};"); ids.append(p)
        lids = []
        for a, b in zip(ids, ids[1:] + ids[:1]):
            l += 1; lines.append(f"Line({l}) = {{{a}, {b}}};"); lids.append(l)
        l += 1; lines.append(f"Curve Loop({l}) = {{{', '.join(map(str, lids))}}};")
        s += 1; lines.append(f"Plane Surface({s}) = {{{l}}};")
        named.setdefault("gap_rest", []).append((s, poly))
    rf, zf = g.far_extent()
    s += 1; lines.append(f"Rectangle({s}) = {{0, {-zf!r}, 0, {rf!r}, {2*zf!r}}};")
    lines.append(f"BooleanFragments{{ Surface{{{s}}}; Delete; }}{{ Surface{{1:{s-1}}}; Delete; }}")
    lines.append("all() = Surface{:};")
    lines.append("air() = all();")
    eps = 1e-6
    for name, items in named.items():
        for _, poly in items:
            rs = [q[0] for q in poly]; zs = [q[1] for q in poly]
            lines.append(f"tmp() = Surface In BoundingBox{{{min(rs)-eps!r}, {min(zs)-eps!r}, -1, {max(rs)+eps!r}, {max(zs)+eps!r}, 1}};")
            lines.append(f"{name}_() += tmp();")
        lines.append(f'Physical Surface("{name}") = {{{name}_()}};')
        lines.append(f"air() -= {{{name}_()}};")
    lines.append('Physical Surface("air") = {air()};')
    open(path, "w").write("\n".join(lines) + "\n")
    return named
