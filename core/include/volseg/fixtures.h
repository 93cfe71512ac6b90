// Procedural attributed meshes for tests, samples and benchmarks.
// Each is closed, manifold, outward-oriented and free of self-intersections.
#pragma once

#include "volseg/mesh.h"

namespace volseg::fixtures {

// Icosphere of `radius` (mm) with `subdivisions` loop subdivisions (4 → 5,120
// faces); faces whose centroid has z > cap_z carry label 1 ("cap"), others 0.
AttributedMesh sphere_with_cap(double radius = 25, int subdivisions = 4, double cap_z = 10);

// Axis-aligned cube of edge `size` centred at the origin, each face an n×n
// grid of quads split in two; face k (−x,+x,−y,+y,−z,+z) carries label k.
AttributedMesh cube_six_colors(double size = 20, int n = 8);

// Torus around z, major radius R, minor r, nu × nv quads; label 0 except two
// bands of the tube, label 1 at angle u in [0, band) and label 2 at [π, π+band).
AttributedMesh torus_two_bands(double R = 20, double r = 7, int nu = 96, int nv = 32,
                               double band = 0.7);

// Surface of revolution about z: two balls of radius `ball` at z = ±half_length
// joined by a bar of radius `bar`; faces on the bar with |z| < ring_half_width
// carry label 1 ("ring"), the rest label 0. The ring is locked between the
// two ends: it cannot be pulled off in one piece.
AttributedMesh dumbbell_with_ring(double ball = 12, double bar = 5, double half_length = 25,
                                  double ring_half_width = 6, int segments = 64, int rings = 160);

}  // namespace volseg::fixtures
