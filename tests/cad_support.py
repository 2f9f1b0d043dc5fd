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


def _faces(gmsh):
    """Each surface of the current (fragmented, straight-edged) gmsh model: its physical name and its boundary
    loops, each a list of (curve tag, start point tag, end point tag) in order."""
    names = {}
    for dim, group in gmsh.model.getPhysicalGroups(2):
        for tag in gmsh.model.getEntitiesForPhysicalGroup(dim, group):
            names[int(tag)] = gmsh.model.getPhysicalName(dim, group)
    faces = []
    for _, tag in gmsh.model.getEntities(2):
        _, curve_loops = gmsh.model.occ.getCurveLoops(tag)
        loops = []
        for curves in curve_loops:
            ends = {}
            for c in (abs(int(c)) for c in curves):
                assert gmsh.model.getType(1, c) == "Line", "the writer draws straight edges only"
                ends[c] = tuple(abs(p) for _, p in gmsh.model.getBoundary([(1, c)], combined=False))
            order = list(ends)
            # walk the loop from the end of the first edge that the second does not touch
            a, b = ends[order[0]]
            at = a if len(order) > 1 and b in ends[order[1]] else b
            chain = []
            for c in order:
                start, end = ends[c] if ends[c][0] == at else ends[c][::-1]
                chain.append((c, start, end))
                at = end
            loops.append(chain)
        faces.append((names[int(tag)], loops))
    return faces


def write_step_one_product(geo, path, unit="mm"):
    """Write the model of the .geo file ``geo`` as a STEP AP214 file the way a CAD system that keeps one part
    does: one product, one open shell of all faces with shared vertices and edges, each face named by its region
    (``ADVANCED_FACE('core', ...)``), lengths in ``unit`` ("mm" or "m"). Straight-edged planar models only."""
    import gmsh

    scale = {"mm": 1000.0, "m": 1.0}[unit]
    gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.merge(str(geo))
        faces = _faces(gmsh)
        xyz = {int(p): gmsh.model.getValue(0, int(p), []) for _, p in gmsh.model.getEntities(0)}
    finally:
        gmsh.finalize()
    lines, count = [], [0]

    def add(text):
        count[0] += 1
        lines.append(f"#{count[0]} = {text};")
        return f"#{count[0]}"

    def real(x, factor=None):
        text = repr(float(x * (scale if factor is None else factor))).upper()  # STEP: a point, and E
        return text if "." in text else text.replace("E", ".E") if "E" in text else text + "."

    prefix = ".MILLI." if unit == "mm" else "$"
    length = add(f"( LENGTH_UNIT() NAMED_UNIT(*) SI_UNIT({prefix},.METRE.) )")
    angle = add("( NAMED_UNIT(*) PLANE_ANGLE_UNIT() SI_UNIT($,.RADIAN.) )")
    solid = add("( NAMED_UNIT(*) SI_UNIT($,.STERADIAN.) SOLID_ANGLE_UNIT() )")
    accuracy = add(
        f"UNCERTAINTY_MEASURE_WITH_UNIT(LENGTH_MEASURE({real(1e-10)}),{length},'distance_accuracy_value','')"
    )
    context = add(
        f"( GEOMETRIC_REPRESENTATION_CONTEXT(3) GLOBAL_UNCERTAINTY_ASSIGNED_CONTEXT(({accuracy})) "
        f"GLOBAL_UNIT_ASSIGNED_CONTEXT(({length},{angle},{solid})) REPRESENTATION_CONTEXT('','') )"
    )
    origin = add("CARTESIAN_POINT('',(0.,0.,0.))")
    z_axis, x_axis = add("DIRECTION('',(0.,0.,1.))"), add("DIRECTION('',(1.,0.,0.))")
    placement = add(f"AXIS2_PLACEMENT_3D('',{origin},{z_axis},{x_axis})")
    plane = add(f"PLANE('',{placement})")

    def point(x, y):
        return add(f"CARTESIAN_POINT('',({real(x)},{real(y)},0.))")

    vertices = {p: add(f"VERTEX_POINT('',{point(x, y)})") for p, (x, y, _) in xyz.items()}
    edges = {}

    def edge(curve, start, end):
        if curve not in edges:
            (x0, y0, _), (x1, y1, _) = xyz[start], xyz[end]
            d = ((x1 - x0) ** 2 + (y1 - y0) ** 2) ** 0.5
            direction = add(f"DIRECTION('',({real((x1 - x0) / d, 1)},{real((y1 - y0) / d, 1)},0.))")
            vector = add(f"VECTOR('',{direction},{real(d)})")
            line = add(f"LINE('',{point(x0, y0)},{vector})")
            edges[curve] = (add(f"EDGE_CURVE('',{vertices[start]},{vertices[end]},{line},.T.)"), start)
        tag, first = edges[curve]
        return add(f"ORIENTED_EDGE('',*,*,{tag},{'.T.' if first == start else '.F.'})")

    def signed_area(chain):
        pts = [xyz[s][:2] for _, s, _ in chain]
        return 0.5 * sum(a[0] * b[1] - b[0] * a[1] for a, b in zip(pts, pts[1:] + pts[:1]))

    step_faces = []
    for name, loops in faces:
        outer = max(loops, key=lambda chain: abs(signed_area(chain)))
        bounds = []
        for chain in loops:
            ccw = chain is outer  # the outer loop counter-clockwise about +z, holes clockwise
            if (signed_area(chain) > 0) != ccw:
                chain = [(c, e, s) for c, s, e in reversed(chain)]
            loop = add(f"EDGE_LOOP('',({','.join(edge(*item) for item in chain)}))")
            kind = "FACE_OUTER_BOUND" if chain is outer or ccw else "FACE_BOUND"
            bounds.append(add(f"{kind}('',{loop},.T.)"))
        step_faces.append(add(f"ADVANCED_FACE('{name}',({','.join(bounds)}),{plane},.T.)"))
    shell = add(f"OPEN_SHELL('',({','.join(step_faces)}))")
    model = add(f"SHELL_BASED_SURFACE_MODEL('',({shell}))")
    app = add("APPLICATION_CONTEXT('core data for automotive mechanical design processes')")
    add(f"APPLICATION_PROTOCOL_DEFINITION('international standard','automotive_design',2000,{app})")
    product_context = add(f"PRODUCT_CONTEXT('',{app},'mechanical')")
    product = add(f"PRODUCT('piston','piston','',({product_context}))")
    formation = add(f"PRODUCT_DEFINITION_FORMATION('','',{product})")
    definition_context = add(f"PRODUCT_DEFINITION_CONTEXT('part definition',{app},'design')")
    definition = add(f"PRODUCT_DEFINITION('design','',{formation},{definition_context})")
    shape = add(f"PRODUCT_DEFINITION_SHAPE('','',{definition})")
    representation = add(f"MANIFOLD_SURFACE_SHAPE_REPRESENTATION('',({placement},{model}),{context})")
    add(f"SHAPE_DEFINITION_REPRESENTATION({shape},{representation})")
    header = (
        "ISO-10303-21;\nHEADER;\nFILE_DESCRIPTION(('mrdesign test fixture'),'2;1');\n"
        "FILE_NAME('piston','',(''),(''),'mrdesign tests','','');\n"
        "FILE_SCHEMA(('AUTOMOTIVE_DESIGN { 1 0 10303 214 1 1 1 1 }'));\nENDSEC;\nDATA;\n"
    )
    with open(path, "w") as fh:
        fh.write(header + "\n".join(lines) + "\nENDSEC;\nEND-ISO-10303-21;\n")


def write_step_per_face(geo, path, unit="mm"):
    """Write the model of the .geo file ``geo`` as gmsh's OpenCASCADE exporter does: one STEP product per face,
    edges not shared between them; each product named by its face's region (as a CAD system names its parts),
    lengths in ``unit``: "mm" (coordinates scaled to millimetres) or "m" (metres, the unit stated as metre).
    ``unit="mislabelled"`` keeps metres under gmsh's millimetre label (a file drawn in m, labelled mm)."""
    import re

    import gmsh

    gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.merge(str(geo))
        names = [name for name, _ in _faces(gmsh)]
        if unit == "mm":
            gmsh.model.occ.dilate(gmsh.model.getEntities(2), 0, 0, 0, 1000, 1000, 1)
            gmsh.model.occ.synchronize()
        gmsh.write(str(path))
    finally:
        gmsh.finalize()
    text = open(path).read()
    # products "<translator> 1.<k>" are the faces in the order of their tags
    text, n = re.subn(
        r"PRODUCT\('([^']*) (\d+)\.(\d+)',\s*'[^']*'",
        lambda m: f"PRODUCT('{names[int(m.group(3)) - 1]}','{names[int(m.group(3)) - 1]}'",
        text,
    )
    assert n == len(names), (n, len(names))
    if unit == "m":
        text = text.replace("SI_UNIT(.MILLI.,.METRE.)", "SI_UNIT($,.METRE.)")
    with open(path, "w") as fh:
        fh.write(text)


def inside_points(geo) -> dict:
    """A point inside each face of the .geo model, by region: {name: [[r, z], ...]} [m] (a triangle centroid of
    a coarse mesh: inside whatever the face's shape)."""
    import gmsh

    gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.merge(str(geo))
        gmsh.model.mesh.generate(2)
        points = {}
        for name, _ in _faces(gmsh):
            points.setdefault(name, [])
        for dim, group in gmsh.model.getPhysicalGroups(2):
            name = gmsh.model.getPhysicalName(dim, group)
            for tag in gmsh.model.getEntitiesForPhysicalGroup(dim, group):
                _, _, nodes = gmsh.model.mesh.getElements(2, tag)
                corners = [gmsh.model.mesh.getNode(int(n))[0] for n in nodes[0][:3]]
                points[name].append([sum(c[0] for c in corners) / 3, sum(c[1] for c in corners) / 3])
    finally:
        gmsh.finalize()
    return points
