// --repair: what scans, slicer exports and CAD tessellations bring, mended with
// CGAL 5.5 before validation (validate.h, RepairReport):
//   1. faces with a repeated vertex index and exact duplicate faces dropped;
//   2. the soup oriented and made a polygon mesh (PMP::orient_polygon_soup);
//   3. zero-area faces: PMP::remove_degenerate_faces (exact), then
//      PMP::experimental::remove_almost_degenerate_faces on the faces below
//      validation's area threshold (caps flipped, needles collapsed);
//   4. holes up to repair_max_hole_edges edges: PMP::triangulate_refine_and_fair_hole;
//   5. self-intersections (unless check_self_intersections is off):
//      PMP::experimental::remove_self_intersections (CGAL 5.5 has no
//      autorefine; it removes and re-fills the faces involved).
// New faces take the label of a neighbouring face (for a hole, the label most
// of its rim has). Validation then runs on the result as usual.
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/bbox.h>
#include <CGAL/Polygon_mesh_processing/border.h>
#include <CGAL/Polygon_mesh_processing/orient_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/polygon_soup_to_polygon_mesh.h>
#include <CGAL/Polygon_mesh_processing/repair_degeneracies.h>
#include <CGAL/Polygon_mesh_processing/repair_self_intersections.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Polygon_mesh_processing/triangulate_hole.h>
#include <CGAL/Surface_mesh.h>

#include <algorithm>
#include <cmath>
#include <deque>
#include <map>
#include <set>

#include "volseg/validate.h"

namespace volseg {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using Mesh = CGAL::Surface_mesh<Point>;
using Face = Mesh::Face_index;
namespace PMP = CGAL::Polygon_mesh_processing;
constexpr uint32_t kUnlabelled = ~uint32_t{0};

double face_area(const Mesh& m, Face f) {
  const auto h = m.halfedge(f);
  return std::sqrt(CGAL::squared_area(m.point(m.source(h)), m.point(m.target(h)), m.point(m.target(m.next(h)))));
}

// Steps 1-2: the mesh as a CGAL polygon mesh, labels in "f:label".
bool to_surface_mesh(const TriMesh& in, Mesh& out, RepairReport& report) {
  std::vector<Point> points;
  points.reserve(in.positions.size());
  for (const Vec3& p : in.positions) points.emplace_back(p[0], p[1], p[2]);
  std::vector<std::vector<std::size_t>> polygons;
  std::vector<uint32_t> labels;
  std::set<std::array<uint32_t, 3>> seen;
  for (size_t f = 0; f < in.triangles.size(); ++f) {
    const Tri& t = in.triangles[f];
    std::array<uint32_t, 3> key{t[0], t[1], t[2]};
    std::sort(key.begin(), key.end());
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2] || !seen.insert(key).second) {
      ++report.duplicate_faces_removed;
      continue;
    }
    polygons.push_back({t[0], t[1], t[2]});
    labels.push_back(in.face_labels[f]);
  }
  if (!PMP::is_polygon_soup_a_polygon_mesh(polygons)) PMP::orient_polygon_soup(points, polygons);
  if (!PMP::is_polygon_soup_a_polygon_mesh(polygons)) return false;
  PMP::polygon_soup_to_polygon_mesh(points, polygons, out);
  auto label = out.add_property_map<Face, uint32_t>("f:label", kUnlabelled).first;
  for (Face f : out.faces())
    if (static_cast<size_t>(f.idx()) < labels.size()) label[f] = labels[f.idx()];
  return true;
}

// Step 3.
void remove_zero_area_faces(Mesh& m, double min_area, RepairReport& report) {
  auto below = [&] {
    std::vector<Face> out;
    for (Face f : m.faces())
      if (!(face_area(m, f) >= min_area)) out.push_back(f);
    return out;
  };
  const size_t before = below().size();
  if (before == 0) return;
  PMP::remove_degenerate_faces(m);
  m.collect_garbage();
  if (auto rest = below(); !rest.empty()) {
    // Caps: an angle over 179 degrees; needles: longest / shortest edge over 1e3;
    // collapse edges shorter than the face's own scale.
    PMP::experimental::remove_almost_degenerate_faces(rest, m, std::cos(179.0 * CGAL_PI / 180.0), 1e3,
                                                      std::sqrt(min_area) * 1e3);
    m.collect_garbage();
  }
  const size_t after = below().size();
  report.degenerate_faces_removed = before > after ? before - after : 0;
}

// Step 4.
void fill_holes(Mesh& m, size_t max_edges, RepairReport& report) {
  auto label = m.property_map<Face, uint32_t>("f:label").first;
  std::vector<Mesh::Halfedge_index> borders;
  PMP::extract_boundary_cycles(m, std::back_inserter(borders));
  for (auto h : borders) {
    std::map<uint32_t, size_t> rim;
    size_t edges = 0;
    for (auto b : CGAL::halfedges_around_face(h, m)) {
      ++edges;
      ++rim[label[m.face(m.opposite(b))]];
    }
    if (edges > max_edges) {
      ++report.holes_left;
      continue;
    }
    const uint32_t l = std::max_element(rim.begin(), rim.end(), [](auto& a, auto& b) { return a.second < b.second; })->first;
    std::vector<Face> added;
    PMP::triangulate_refine_and_fair_hole(m, h, std::back_inserter(added), CGAL::Emptyset_iterator());
    for (Face f : added) label[f] = l;
    ++report.holes_filled;
    report.hole_faces_added += added.size();
  }
}

// Step 5.
void remove_self_intersections(Mesh& m, RepairReport& report) {
  std::vector<std::pair<Face, Face>> pairs;
  PMP::self_intersections(m, std::back_inserter(pairs));
  report.self_intersections_found = pairs.size();
  if (pairs.empty()) return;
  PMP::experimental::remove_self_intersections(m, PMP::parameters::preserve_genus(false));
  m.collect_garbage();
}

// Faces CGAL made (unlabelled) take a labelled neighbour's label.
void propagate_labels(Mesh& m) {
  auto label = m.property_map<Face, uint32_t>("f:label").first;
  std::deque<Face> queue;
  for (Face f : m.faces())
    if (label[f] != kUnlabelled) queue.push_back(f);
  while (!queue.empty()) {
    const Face f = queue.front();
    queue.pop_front();
    for (auto h : CGAL::halfedges_around_face(m.halfedge(f), m)) {
      const Face g = m.face(m.opposite(h));
      if (g != Mesh::null_face() && label[g] == kUnlabelled) {
        label[g] = label[f];
        queue.push_back(g);
      }
    }
  }
}

TriMesh from_surface_mesh(Mesh& m) {
  m.collect_garbage();
  auto label = m.property_map<Face, uint32_t>("f:label").first;
  TriMesh out;
  for (auto v : m.vertices()) {
    const Point& p = m.point(v);
    out.positions.push_back({p.x(), p.y(), p.z()});
  }
  for (Face f : m.faces()) {
    Tri t{};
    int k = 0;
    for (auto v : CGAL::vertices_around_face(m.halfedge(f), m)) t[k++] = static_cast<uint32_t>(v.idx());
    out.triangles.push_back(t);
    out.face_labels.push_back(label[f] == kUnlabelled ? 0 : label[f]);
  }
  return out;
}

}  // namespace

std::string RepairReport::summary() const {
  std::string s = "repair: " + std::to_string(faces_before) + " -> " + std::to_string(faces_after) + " faces";
  if (duplicate_faces_removed) s += ", " + std::to_string(duplicate_faces_removed) + " repeated-index/duplicate faces dropped";
  if (degenerate_faces_removed) s += ", " + std::to_string(degenerate_faces_removed) + " zero-area faces removed";
  if (holes_filled) s += ", " + std::to_string(holes_filled) + " holes filled with " + std::to_string(hole_faces_added) + " faces";
  if (holes_left) s += ", " + std::to_string(holes_left) + " holes too large to fill";
  if (self_intersections_found)
    s += ", " + std::to_string(self_intersections_found) + " intersecting face pairs re-meshed";
  if (!note.empty()) s += " (" + note + ")";
  return s;
}

Result<TriMesh> repair_mesh(const TriMesh& mesh, const ValidateOptions& options, RepairReport& report,
                            Context& ctx) {
  report = {};
  report.ran = true;
  report.faces_before = mesh.num_faces();
  try {
    Mesh m;
    if (!to_surface_mesh(mesh, m, report)) {
      report.note = "the faces do not form an orientable surface; left as they are";
      report.faces_after = mesh.num_faces();
      return mesh;
    }
    if (Status s = ctx.check(); !s) return s.error();
    const CGAL::Bbox_3 box = CGAL::Polygon_mesh_processing::bbox(m);
    const double diag2 = CGAL::square(box.xmax() - box.xmin()) + CGAL::square(box.ymax() - box.ymin()) +
                         CGAL::square(box.zmax() - box.zmin());
    remove_zero_area_faces(m, options.degenerate_area_rel * diag2, report);
    if (Status s = ctx.check(); !s) return s.error();
    fill_holes(m, options.repair_max_hole_edges, report);
    if (Status s = ctx.check(); !s) return s.error();
    if (options.check_self_intersections) remove_self_intersections(m, report);
    propagate_labels(m);
    TriMesh out = from_surface_mesh(m);
    report.faces_after = out.num_faces();
    return out;
  } catch (const std::exception& e) {
    return make_error(ErrorCode::kInternal, std::string("--repair: CGAL failed: ") + e.what());
  }
}

}  // namespace volseg
