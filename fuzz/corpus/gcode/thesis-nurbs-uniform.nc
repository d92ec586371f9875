%
(kerf: the NURBS of section 6.2 of the thesis this project comes from,)
("Interpolation algorithms for machining parametric curves", with all weights 1:)
(the thesis' comparison case. Degree 2 = rank P3; 7 control points;)
(knots 0 0 0 0.25 0.5 0.5 0.75 1 1 1: one K per control-point block, then P K-only blocks.)
(F12000 mm/min = 200 mm/s. A different curve from thesis-nurbs.nc: 924.17857 mm long.)
G90 G17 G21 G94
G00 X0. Y0.
G06.2 P3 K0. X0. Y0. R1. F12000.
K0. X-150. Y-150. R1.
K0. X-150. Y150. R1.
K0.25 X0. Y0. R1.
K0.5 X150. Y-150. R1.
K0.5 X150. Y150. R1.
K0.75 X0. Y0. R1.
K1.
K1.
K1.
M30
%
