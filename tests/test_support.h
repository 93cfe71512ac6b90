// Shared helpers for the volseg tests: fixtures, real meshes, mesh checks.
#pragma once

#include <filesystem>
#include <string>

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

// Runs a shell command, stderr joined to stdout: its output, prefixed with
// "exit N: " when it failed.
std::string run_command(const std::string& command);

}  // namespace volseg::test
