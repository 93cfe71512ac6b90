// smooth_interfaces()' checks of its options and inputs: kInvalidOption with
// the first thing that does not fit.
#include <cmath>
#include <string>

#include "detail/first_where.h"
#include "smooth/smoother.h"

namespace volseg::smooth {

Status check_options(const SmoothOptions& o) {
  auto bad = [](const std::string& what) {
    return Status(make_error(ErrorCode::kInvalidOption, "smooth: " + what));
  };
  auto finite = [](double x) { return std::isfinite(x); };
  if (!finite(o.min_thickness_mm) || o.min_thickness_mm < 0) return bad("min_thickness_mm must be >= 0");
  if (!finite(o.gamma) || o.gamma < 0) return bad("gamma must be >= 0");
  if (o.population < 4) return bad("population must be >= 4 (DE/rand/1 needs three donors)");
  if (o.vertex_population < 4 || o.vertex_population > 64)
    return bad("vertex_population must be in [4, 64] (DE/rand/1 needs three donors)");
  if (o.vertex_generations < 1 || o.vertex_generations > 100000) return bad("vertex_generations must be in [1, 100000]");
  if (!finite(o.vertex_tolerance) || o.vertex_tolerance < 0) return bad("vertex_tolerance must be >= 0");
  if (o.de_scope != DeScope::kVertex && o.de_scope != DeScope::kInterface) return bad("unknown de_scope");
  if (!finite(o.de_f) || o.de_f <= 0 || o.de_f > 2) return bad("de_f must be in (0, 2]");
  if (!finite(o.de_cr) || o.de_cr < 0 || o.de_cr > 1) return bad("de_cr must be in [0, 1]");
  if (o.generations < 1) return bad("generations must be >= 1");
  if (o.outer_iterations < 1) return bad("outer_iterations must be >= 1");
  if (!finite(o.delta) || o.delta < 0) return bad("delta must be >= 0");
  if (!finite(o.fairing_step) || o.fairing_step <= 0 || o.fairing_step > 1)
    return bad("fairing_step must be in (0, 1]");
  if (o.fairing_sweeps < 1) return bad("fairing_sweeps must be >= 1");
  if (!finite(o.junction_step) || o.junction_step <= 0 || o.junction_step > 1)
    return bad("junction_step must be in (0, 1]");
  if (!finite(o.min_volume_ratio) || o.min_volume_ratio < 0 || o.min_volume_ratio >= 1)
    return bad("min_volume_ratio must be in [0, 1)");
  if (o.backtracking > 30) return bad("backtracking must be <= 30");
  if (o.population > 10000 || o.generations > 100000 || o.outer_iterations > 100000)
    return bad("population, generations or outer_iterations absurdly large");
  return {};
}

Status check_inputs(const TetMesh& tets, const PartSet& ps, const TriMesh& input, bool need_input) {
  auto bad = [](const std::string& what) {
    return Status(make_error(ErrorCode::kInvalidOption, "smooth: " + what));
  };
  const size_t n = ps.positions.size();
  if (tets.positions.size() != n) {
    return bad("the part set has " + std::to_string(n) + " positions, the tet mesh " +
               std::to_string(tets.positions.size()));
  }
  for (size_t v = 0; v < n; ++v)
    for (double c : ps.positions[v])
      if (!std::isfinite(c)) return bad("position " + std::to_string(v) + " is not finite");
  const size_t nt = tets.tets.size();
  const size_t t_bad = detail::first_where(nt, [&](size_t t) {
    const auto& q = tets.tets[t];
    return q[0] >= n || q[1] >= n || q[2] >= n || q[3] >= n;
  });
  if (t_bad < nt)
    for (uint32_t v : tets.tets[t_bad])
      if (v >= n) return bad("tet " + std::to_string(t_bad) + " refers to vertex " + std::to_string(v));
  for (size_t i = 0; i < tets.boundary.size(); ++i) {
    const BoundaryFace& bf = tets.boundary[i];
    if (bf.tet >= tets.tets.size() || bf.local > 3)
      return bad("boundary face " + std::to_string(i) + " names tet " + std::to_string(bf.tet));
  }
  for (size_t i = 0; i < ps.interfaces.size(); ++i)
    for (const Tri& t : ps.interfaces[i].triangles)
      for (uint32_t v : t)
        if (v >= n) return bad("interface " + std::to_string(i) + " refers to vertex " + std::to_string(v));
  for (const Part& p : ps.parts) {
    if (p.global_vertex.size() != p.mesh.positions.size() || p.face_neighbor.size() != p.mesh.triangles.size())
      return bad("part " + std::to_string(p.index) + " has inconsistent array sizes");
    for (uint32_t g : p.global_vertex)
      if (g >= n) return bad("part " + std::to_string(p.index) + " refers to vertex " + std::to_string(g));
    for (const Tri& t : p.mesh.triangles)
      for (uint32_t v : t)
        if (v >= p.global_vertex.size())
          return bad("part " + std::to_string(p.index) + " has a face with local vertex " + std::to_string(v));
  }
  if (need_input) {
    if (input.triangles.empty()) return bad("the input surface has no faces (needed for min_thickness_mm)");
    for (size_t f = 0; f < input.triangles.size(); ++f)
      for (uint32_t v : input.triangles[f])
        if (v >= input.positions.size())
          return bad("input face " + std::to_string(f) + " refers to vertex " + std::to_string(v));
  }
  return {};
}

}  // namespace volseg::smooth
