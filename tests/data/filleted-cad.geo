// A single-coil MR piston whose pole faces have rounded edges (fillets of 0.5, 1, 1.5 and 2 mm at the four
// pole corners along the gap), drawn as a CAD model would be: the r-z half plane (r = x, z = y) in metres,
// OpenCASCADE kernel, named physical surfaces. The rounded-off corners are fluid ("fillets").
SetFactory("OpenCASCADE");

R = 0.016;  g = 0.0008;  pole = 0.006;  coil = 0.010;  depth = 0.004;
flange = 0.002;  rod = 0.005;  wall = 0.004;  ext = 0.025;
f1 = 0.0005;  f2 = 0.001;  f3 = 0.0015;  f4 = 0.002;    // fillet radii, pole corners bottom up
L = 2 * flange + 2 * pole + coil;
z0 = -L / 2;  ri = R + g;  ro = ri + wall;
zlo = z0 - ext;  zhi = -z0 + ext;  far = 5 * (L / 2 + ext);
za = z0 + flange;  zb = za + pole;  zc = zb + coil;  zd = zc + pole;   // pole 1 [za, zb], pole 2 [zc, zd]

// pole 1 [za, zb] and pole 2 [zc, zd], each with its two corners on the gap rounded: lines and quarter circles
Point(101) = {0, za, 0};  Point(102) = {R - f1, za, 0};  Point(103) = {R - f1, za + f1, 0};
Point(104) = {R, za + f1, 0};  Point(105) = {R, zb - f2, 0};  Point(106) = {R - f2, zb - f2, 0};
Point(107) = {R - f2, zb, 0};  Point(108) = {0, zb, 0};
Line(101) = {101, 102};  Circle(102) = {102, 103, 104};  Line(103) = {104, 105};  Circle(104) = {105, 106, 107};
Line(105) = {107, 108};  Line(106) = {108, 101};
Curve Loop(101) = {101:106};  Plane Surface(1) = {101};
Point(111) = {0, zc, 0};  Point(112) = {R - f3, zc, 0};  Point(113) = {R - f3, zc + f3, 0};
Point(114) = {R, zc + f3, 0};  Point(115) = {R, zd - f4, 0};  Point(116) = {R - f4, zd - f4, 0};
Point(117) = {R - f4, zd, 0};  Point(118) = {0, zd, 0};
Line(111) = {111, 112};  Circle(112) = {112, 113, 114};  Line(113) = {114, 115};  Circle(114) = {115, 116, 117};
Line(115) = {117, 118};  Line(116) = {118, 111};
Curve Loop(111) = {111:116};  Plane Surface(3) = {111};
// the corners the fillets round off (fluid): each a square minus a quarter disk
Point(121) = {R, za, 0};  Line(121) = {102, 121};  Line(122) = {121, 104};  Circle(123) = {102, 103, 104};
Curve Loop(121) = {121, 122, -123};  Plane Surface(40) = {121};
Point(131) = {R, zb, 0};  Line(131) = {105, 131};  Line(132) = {131, 107};  Circle(133) = {105, 106, 107};
Curve Loop(131) = {131, 132, -133};  Plane Surface(41) = {131};
Point(141) = {R, zc, 0};  Line(141) = {112, 141};  Line(142) = {141, 114};  Circle(143) = {112, 113, 114};
Curve Loop(141) = {141, 142, -143};  Plane Surface(42) = {141};
Point(151) = {R, zd, 0};  Line(151) = {115, 151};  Line(152) = {151, 117};  Circle(153) = {115, 116, 117};
Curve Loop(151) = {151, 152, -153};  Plane Surface(43) = {151};
Rectangle(2) = {0, zb, 0, R - depth, coil};                      // the neck under the coil
Rectangle(5) = {R - depth, zb, 0, depth, coil};                 // winding
Rectangle(6) = {0, z0, 0, R, flange};                            // lower flange
Rectangle(7) = {0, zd, 0, R, flange};                            // upper flange
Rectangle(8) = {R, za, 0, g, pole};                              // the gap over each pole
Rectangle(9) = {R, zc, 0, g, pole};
Rectangle(10) = {R, z0, 0, g, flange};                           // the rest of the gap
Rectangle(11) = {R, zb, 0, g, coil};
Rectangle(12) = {R, zd, 0, g, flange};
Rectangle(13) = {ri, zlo, 0, wall, zhi - zlo};                   // housing
Rectangle(14) = {0, zlo, 0, ri, ext};                            // fluid below the piston
Rectangle(15) = {rod, -z0, 0, ri - rod, ext};                    // fluid above, around the rod
Rectangle(16) = {0, -z0, 0, rod, ext};                           // rod
Rectangle(17) = {0, -far, 0, far, 2 * far};                      // air to the far boundary
BooleanFragments{ Surface{17}; Delete; }{ Surface{1:3, 5:16, 40:43}; Delete; }

Physical Surface("core") = {1, 2, 3};
Physical Surface("winding") = {5};
Physical Surface("flanges") = {6, 7};
Physical Surface("gap_lower") = {8};
Physical Surface("gap_upper") = {9};
Physical Surface("gap_rest") = {10, 11, 12};
Physical Surface("fillets") = {40:43};
Physical Surface("housing") = {13};
Physical Surface("chambers") = {14, 15};
Physical Surface("rod") = {16};
air() = Surface{:};
air() -= {1:3, 5:16, 40:43};
Physical Surface("air") = {air()};
