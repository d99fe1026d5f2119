// Schäfer & Turek (1996) DFG benchmark 2D-1: channel [0, 2.2] x [0, 0.41] with a cylinder of
// diameter 0.1 centred at (0.2, 0.2). Open it in the gmsh GUI, or mesh it with
//   gmsh -2 -order 2 -setnumber level 2 meshes/dfg_2d1.geo
// dolfinx_leuko sets `level` through ONELAB (benchmarks/dfg_2d1.py).
SetFactory("Built-in");
DefineConstant[ level = {1, Min 0, Max 6, Step 1, Name "Parameters/level"} ];
h_cyl = 0.02 / 2^level;   // size on the cylinder
h_far = 0.08 / 2^level;   // size far from it
L = 2.2; H = 0.41; xc = 0.2; yc = 0.2; r = 0.05;

Point(1) = {0, 0, 0, h_far};  Point(2) = {L, 0, 0, h_far};
Point(3) = {L, H, 0, h_far};  Point(4) = {0, H, 0, h_far};
Point(5) = {xc, yc, 0, h_cyl};
Point(6) = {xc + r, yc, 0, h_cyl}; Point(7) = {xc, yc + r, 0, h_cyl};
Point(8) = {xc - r, yc, 0, h_cyl}; Point(9) = {xc, yc - r, 0, h_cyl};
Line(1) = {1, 2}; Line(2) = {2, 3}; Line(3) = {3, 4}; Line(4) = {4, 1};
Circle(5) = {6, 5, 7}; Circle(6) = {7, 5, 8}; Circle(7) = {8, 5, 9}; Circle(8) = {9, 5, 6};
Curve Loop(1) = {1, 2, 3, 4};
Curve Loop(2) = {5, 6, 7, 8};
Plane Surface(1) = {1, 2};

// size: fine at the cylinder, growing downstream
Field[1] = Distance; Field[1].CurvesList = {5, 6, 7, 8}; Field[1].Sampling = 200;
Field[2] = Threshold; Field[2].InField = 1; Field[2].SizeMin = h_cyl; Field[2].SizeMax = h_far;
Field[2].DistMin = 0.0; Field[2].DistMax = 0.3;
Background Field = 2;
Mesh.MeshSizeExtendFromBoundary = 0;
Mesh.MeshSizeFromPoints = 0;
Mesh.MeshSizeFromCurvature = 0;

Physical Surface("fluid", 1) = {1};
Physical Curve("inlet", 1) = {4};
Physical Curve("outlet", 2) = {2};
Physical Curve("walls", 3) = {1, 3};
Physical Curve("cylinder", 5) = {5, 6, 7, 8};
