// Shared helpers for the volseg tests: fixtures, real meshes, mesh checks.
#pragma once

#include <chrono>
#include <filesystem>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "volseg/discretize.h"
#include "volseg/mesh.h"

namespace volseg::test {

// Path of a real mesh from Debian's libcgal-demo data, extracted at configure
// time (tests/CMakeLists.txt). Fails the calling test if it is missing.
std::filesystem::path real_mesh_path(const std::string& name);

// A fresh, empty temporary directory for the current test.
std::filesystem::path temp_dir();

// Topology of a triangle mesh: counts of edges used once, more than twice,
// and pairs of neighbouring faces that disagree on winding.
struct Topology {
  size_t boundary_edges = 0, nonmanifold_edges = 0, misoriented_edges = 0;
  bool closed_manifold_oriented() const {
    return boundary_edges == 0 && nonmanifold_edges == 0 && misoriented_edges == 0;
  }
};
Topology topology(const TriMesh& mesh);

// Closest-point distance from p to triangle abc (Ericson, Real-Time Collision
// Detection §5.1.5) and to a mesh (brute force), independent of the CGAL
// trees the core uses.
double point_triangle_distance(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c);
double surface_distance(const TriMesh& s, const Vec3& p);

// The collar (fixtures::dumbbell_with_collar) meshed as a default run did
// before TetGen's sizing rerun: -pq1.6a1.703986, 157,649 tets, no timeout.
// One of its Steiner points lies within float32's step of an input edge, so
// an exact export gave the body a zero-area face (issue 21).
DiscretizeOptions collar_steiner_on_edge();

// Runs a shell command, stderr joined to stdout: its output, prefixed with
// "exit N: " when it failed.
std::string run_command(const std::string& command);

// The STL files PrusaSlicer's own mesh check (`prusa-slicer --info`) flags
// (non-manifold, degenerate facets, open or fixed edges, facets removed,
// added or reversed, normals fixed), by the names it prints; "[?] ..." when
// it could not run or reported fewer files.
std::set<std::string> prusa_flagged(const std::vector<std::filesystem::path>& stls);

// fixtures::sphere_with_cap (r 25) with a third band: faces with centroid
// z < -10 get label 2 ("base"). Three parts, two interfaces.
AttributedMesh three_band_sphere();

// Two tet meshes equal bit for bit: positions, tets, neighbours, labels and
// the boundary records (tet, local face, input face), each mismatch reported.
void expect_same_tet_mesh(const TetMesh& a, const TetMesh& b);

// f() became true within `seconds`, asked every `poll`.
template <class F>
bool eventually(F f, double seconds, std::chrono::milliseconds poll = std::chrono::milliseconds(10)) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    if (f()) return true;
    std::this_thread::sleep_for(poll);
  }
  return f();
}

}  // namespace volseg::test
