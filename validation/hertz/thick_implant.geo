// Thick generic glenoid for the Hertz check (docs/MODEL.md §11): the layer between the articular
// sphere (radius R, centre (0,0,R)) and the concentric sphere R + t, cut by the cone from the
// centre through a circular rim of half-extent `rim`. Linear tets, graded from `h_contact`
// within `r_fine` of the glenoid centre, then growing linearly with the distance d:
// h = h_contact + slope (d - r_fine), capped at h_far. Linear tets lose accuracy in the far
// field as (h/d)^2 in energy (the Boussinesq field decays like 1/d), so the slope sets the
// far-field error: 0.15 keeps it near 2 %. Physical surfaces: articular, back.
// Parameters (override with gmsh -setnumber NAME VALUE): R, t, rim, h_contact, r_fine, h_far, slope
SetFactory("OpenCASCADE");
DefineConstant[ R = 30, t = 30, rim = 24, h_contact = 0.3, r_fine = 7, h_far = 15, slope = 0.15 ];
alpha = Asin(rim / R);
L = 1.2 * (R + t);
Sphere(1) = {0, 0, R, R + t};
Sphere(2) = {0, 0, R, R};
Cone(3) = {0, 0, R, 0, 0, -L, 0, L * Tan(alpha)};
BooleanDifference(4) = { Volume{1}; Delete; }{ Volume{2}; Delete; };
BooleanIntersection(5) = { Volume{4}; Delete; }{ Volume{3}; Delete; };
// Classify the boundary: the articular face passes through the origin, the back face
// through (0, 0, -t).
art() = Surface In BoundingBox{-rim - 1, -rim - 1, -0.01, rim + 1, rim + 1, R};
back() = Surface In BoundingBox{-(R+t), -(R+t), -t - 0.01, R + t, R + t, -t + 0.01};
bnd() = Boundary{ Volume{5}; };
art_s[] = {}; back_s[] = {};
For i In {0 : #bnd() - 1}
  bb() = BoundingBox Surface{ bnd(i) };
  // bb = {xmin, ymin, zmin, xmax, ymax, zmax}
  If (bb(2) < -t + 0.01)
    back_s[] += bnd(i);
  ElseIf (bb(2) > -0.01 && bb(2) < 0.01)
    art_s[] += bnd(i);
  EndIf
EndFor
Physical Surface("articular") = art_s[];
Physical Surface("back") = back_s[];
Physical Volume("glenoid") = {5};
Point(100) = {0, 0, 0};
Field[1] = Distance; Field[1].PointsList = {100};
Field[2] = MathEval;
Field[2].F = Sprintf("Max(%g, Min(%g, %g + %g * (F1 - %g)))", h_contact, h_far, h_contact, slope, r_fine);
Background Field = 2;
Mesh.MeshSizeExtendFromBoundary = 0;
Mesh.MeshSizeFromPoints = 0;
Mesh.MeshSizeFromCurvature = 0;
Mesh.ElementOrder = 1;
Mesh.Algorithm3D = 10;
