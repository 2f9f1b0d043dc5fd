// A single-coil MR piston with a steel flux bridge over the coil, drawn as a CAD model would be:
// the r-z half plane (r = x, z = y) in metres, OpenCASCADE kernel, named physical surfaces.
// Read by geometry/bridge-cad.toml; mrdesign meshes it with its own size rules.
SetFactory("OpenCASCADE");

R = 0.016;  g = 0.001;  pole = 0.006;  coil = 0.010;  depth = 0.004;  bridge = 0.0005;
flange = 0.002;  rod = 0.005;  wall = 0.004;  ext = 0.025;
L = 2 * flange + 2 * pole + coil;          // piston length
z0 = -L / 2;  ri = R + g;  ro = ri + wall;
zlo = z0 - ext;  zhi = -z0 + ext;  far = 5 * (L / 2 + ext);

// core: two poles and the neck under the coil; the bridge covers the coil at the gap
Rectangle(1) = {0, z0 + flange, 0, R, pole};
Rectangle(2) = {0, z0 + flange + pole, 0, R - depth, coil};
Rectangle(3) = {0, z0 + flange + pole + coil, 0, R, pole};
Rectangle(4) = {R - bridge, z0 + flange + pole, 0, bridge, coil};
Rectangle(5) = {R - depth, z0 + flange + pole, 0, depth - bridge, coil};   // winding
Rectangle(6) = {0, z0, 0, R, flange};                                      // lower flange
Rectangle(7) = {0, -z0 - flange, 0, R, flange};                            // upper flange
// the gap over each pole, and the rest of it (over the flanges and the bridge)
Rectangle(8) = {R, z0 + flange, 0, g, pole};
Rectangle(9) = {R, z0 + flange + pole + coil, 0, g, pole};
Rectangle(10) = {R, z0, 0, g, flange};
Rectangle(11) = {R, z0 + flange + pole, 0, g, coil};
Rectangle(12) = {R, -z0 - flange, 0, g, flange};
Rectangle(13) = {ri, zlo, 0, wall, zhi - zlo};                              // housing
Rectangle(14) = {0, zlo, 0, ri, ext};                                       // fluid below the piston
Rectangle(15) = {rod, -z0, 0, ri - rod, ext};                               // fluid above, around the rod
Rectangle(16) = {0, -z0, 0, rod, ext};                                      // rod
Rectangle(17) = {0, -far, 0, far, 2 * far};                                 // air to the far boundary
BooleanFragments{ Surface{17}; Delete; }{ Surface{1:16}; Delete; }

// the pieces keep their numbers (Geometry.OCCBooleanPreserveNumbering); the air is the rest
Physical Surface("core") = {1, 2, 3};
Physical Surface("bridge") = {4};
Physical Surface("winding") = {5};
Physical Surface("flanges") = {6, 7};
Physical Surface("gap_lower") = {8};
Physical Surface("gap_upper") = {9};
Physical Surface("gap_rest") = {10, 11, 12};
Physical Surface("housing") = {13};
Physical Surface("chambers") = {14, 15};
Physical Surface("rod") = {16};
air() = Surface{:};
air() -= {1:16};
Physical Surface("air") = {air()};
