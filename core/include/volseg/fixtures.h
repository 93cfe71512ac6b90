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
// carry label 1 ("ring"), the rest label 0. The painted band is only on the
// surface: stage 2 gives the ring region the bar's whole cross-section (a
// slab between two flat disks), so the ring part is not locked.
AttributedMesh dumbbell_with_ring(double ball = 12, double bar = 5, double half_length = 25,
                                  double ring_half_width = 6, int segments = 64, int rings = 160);

// The same dumbbell whose bar carries a raised collar (radius `collar`,
// |z| <= collar_half_width): the collar's cylinder and flanks carry label 1
// ("ring") except a sector of `key_degrees` around +x, the rest label 0. The
// key joins both ends' surfaces into one body region, and the collar is thin
// against the bar's radius, so stage 2 gives the body the bar's core: the ring
// part wraps the body's bar between the balls and can only come off cut in
// pieces. Profile points are about `step` mm apart.
AttributedMesh dumbbell_with_collar(double ball = 12, double bar = 6, double half_length = 25,
                                    double collar = 9, double collar_half_width = 2,
                                    double key_degrees = 30, int segments = 48,
                                    double step = 1.0);

}  // namespace volseg::fixtures
