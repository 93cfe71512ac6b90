// Prepares one benchmark input from a libcgal-demo mesh (bench/README.md):
//   1. close every hole (CGAL triangulate_refine_and_fair_hole; lion and the
//      dragon are open scans),
//   2. scale uniformly so that the longest bounding-box side is --size-mm and
//      centre the box at the origin (the minimum wall thickness and the slicer
//      work in millimetres, so every model is printed at the same size),
//   3. unless --no-remesh, isotropic remeshing (CGAL, 3 iterations, sharp
//      edges of more than 60 degrees kept as constraints so fandisk stays
//      crisp) to about --target-vertices vertices,
//   4. repair self-intersections locally (CGAL remove_self_intersections),
//      flip or collapse the faces of (near) zero area that volseg's validation
//      refuses, and refuse a result that is still open, self-intersecting or
//      degenerate.
// Deterministic: same source and switches, same output bytes.
//
//   prepare_inputs SRC.off OUT.off [--target-vertices N] [--size-mm S] [--no-remesh]
//
// Prints one JSON line describing the result (vertices, faces, holes filled,
// genus, sharp edges) on stdout.
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/border.h>
#include <CGAL/Polygon_mesh_processing/bbox.h>
#include <CGAL/Polygon_mesh_processing/connected_components.h>
#include <CGAL/Polygon_mesh_processing/detect_features.h>
#include <CGAL/Polygon_mesh_processing/measure.h>
#include <CGAL/Polygon_mesh_processing/orientation.h>
#include <CGAL/Polygon_mesh_processing/remesh.h>
#include <CGAL/Polygon_mesh_processing/repair_self_intersections.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Polygon_mesh_processing/triangulate_faces.h>
#include <CGAL/Polygon_mesh_processing/triangulate_hole.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/boost/graph/Euler_operations.h>
#include <CGAL/boost/graph/IO/OFF.h>
#include <CGAL/boost/graph/helpers.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <iterator>
#include <optional>
#include <string>
#include <vector>

namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using Mesh = CGAL::Surface_mesh<Point>;
namespace PMP = CGAL::Polygon_mesh_processing;

int fail(const std::string& what) {
  std::fprintf(stderr, "prepare_inputs: %s\n", what.c_str());
  return 1;
}

// Closes every hole; returns how many there were.
int fill_holes(Mesh& mesh) {
  std::vector<Mesh::Halfedge_index> borders;
  PMP::extract_boundary_cycles(mesh, std::back_inserter(borders));
  for (auto h : borders) {
    std::vector<Mesh::Face_index> faces;
    std::vector<Mesh::Vertex_index> vertices;
    PMP::triangulate_refine_and_fair_hole(mesh, h, std::back_inserter(faces),
                                          std::back_inserter(vertices));
  }
  return static_cast<int>(borders.size());
}

void normalize(Mesh& mesh, double size_mm) {
  CGAL::Bbox_3 box = PMP::bbox(mesh);
  const double side = std::max({box.xmax() - box.xmin(), box.ymax() - box.ymin(),
                                box.zmax() - box.zmin()});
  const double s = size_mm / side;
  const double cx = (box.xmin() + box.xmax()) / 2, cy = (box.ymin() + box.ymax()) / 2,
               cz = (box.zmin() + box.zmax()) / 2;
  for (auto v : mesh.vertices()) {
    const Point& p = mesh.point(v);
    mesh.point(v) = Point((p.x() - cx) * s, (p.y() - cy) * s, (p.z() - cz) * s);
  }
}

// Remeshes a copy of `source` to edge length e; returns it with the sharp-edge count.
Mesh remesh(const Mesh& source, double e, size_t& sharp_edges) {
  Mesh mesh = source;
  auto eif = mesh.add_property_map<Mesh::Edge_index, bool>("e:sharp", false).first;
  PMP::detect_sharp_edges(mesh, 60.0, eif);
  sharp_edges = 0;
  for (auto ed : mesh.edges()) sharp_edges += eif[ed] ? 1 : 0;
  PMP::isotropic_remeshing(faces(mesh), e, mesh,
                           PMP::parameters::number_of_iterations(3)
                               .edge_is_constrained_map(eif)
                               .protect_constraints(false)
                               .relax_constraints(false));
  mesh.collect_garbage();
  return mesh;
}

double face_area(const Mesh& mesh, Mesh::Face_index f) {
  const auto h = mesh.halfedge(f);
  return std::sqrt(CGAL::squared_area(mesh.point(mesh.source(h)), mesh.point(mesh.target(h)),
                                      mesh.point(mesh.target(mesh.next(h)))));
}

std::vector<Mesh::Face_index> faces_below(const Mesh& mesh, double min_area) {
  std::vector<Mesh::Face_index> out;
  for (auto f : mesh.faces())
    if (!(face_area(mesh, f) >= min_area)) out.push_back(f);
  return out;
}

// Faces of (near) zero area, as the self-intersection repair can leave them
// (the dragon at 50k vertices: one face of 1e-15 mm^2, its apex on the
// opposite edge). A cap (a vertex on the opposite edge) goes by flipping that
// edge, a needle (two vertices together) by collapsing the short edge, when
// the mesh stays a manifold. Returns how many operations were made.
size_t fix_degenerate_faces(Mesh& mesh, double min_area) {
  size_t fixed = 0;
  for (int round = 0; round < 8; ++round) {
    const auto below = faces_below(mesh, min_area);
    if (below.empty()) break;
    bool any = false;
    for (auto f : below) {
      if (mesh.is_removed(f) || face_area(mesh, f) >= min_area) continue;
      Mesh::Halfedge_index hs = mesh.halfedge(f), hl = hs;
      auto length = [&](Mesh::Halfedge_index h) {
        return std::sqrt(CGAL::squared_distance(mesh.point(mesh.source(h)), mesh.point(mesh.target(h))));
      };
      for (auto h : CGAL::halfedges_around_face(mesh.halfedge(f), mesh)) {
        if (length(h) < length(hs)) hs = h;
        if (length(h) > length(hl)) hl = h;
      }
      if (length(hs) < 1e-3 * length(hl)) {
        const auto e = mesh.edge(hs);
        if (CGAL::Euler::does_satisfy_link_condition(e, mesh)) {
          CGAL::Euler::collapse_edge(e, mesh);
          any = true, ++fixed;
        }
      } else if (!mesh.is_border(mesh.opposite(hl))) {
        const auto p = mesh.target(mesh.next(hl));
        const auto q = mesh.target(mesh.next(mesh.opposite(hl)));
        if (p != q && !CGAL::halfedge(p, q, mesh).second) {
          CGAL::Euler::flip_edge(hl, mesh);
          any = true, ++fixed;
        }
      }
    }
    if (!any) break;
  }
  mesh.collect_garbage();
  return fixed;
}

struct PrepareArgs {
  std::string src, out;
  double target_vertices = 60'000, size_mm = 100;
  bool do_remesh = true;
};

// The exit code when the command line is wrong, else nullopt.
std::optional<int> parse_args(int argc, char** argv, PrepareArgs& a) {
  if (argc < 3) {
    std::fprintf(stderr,
                 "usage: prepare_inputs SRC.off OUT.off [--target-vertices N] [--size-mm S] "
                 "[--no-remesh]\n");
    return 2;
  }
  a.src = argv[1];
  a.out = argv[2];
  for (int i = 3; i < argc; ++i) {
    std::string arg = argv[i];
    if (arg == "--target-vertices" && i + 1 < argc) a.target_vertices = std::atof(argv[++i]);
    else if (arg == "--size-mm" && i + 1 < argc) a.size_mm = std::atof(argv[++i]);
    else if (arg == "--no-remesh") a.do_remesh = false;
    else return fail("unknown argument " + arg);
  }
  if (!(a.target_vertices >= 100) || !(a.size_mm > 0)) return fail("bad --target-vertices/--size-mm");
  return std::nullopt;
}

// Isotropic remeshing to about `target_vertices`, with one correction of the edge length.
Mesh remesh_to(const Mesh& mesh, double target_vertices, size_t& sharp) {
  // Equilateral triangles of edge e: F ~ 2V, area = F * sqrt(3)/4 e^2.
  const double area = PMP::area(mesh);
  double e = std::sqrt(2 * area / (std::sqrt(3.0) * target_vertices));
  Mesh result = remesh(mesh, e, sharp);
  // One correction: remeshing lands within tens of percent of the estimate.
  const double got = static_cast<double>(result.number_of_vertices());
  if (got < 0.85 * target_vertices || got > 1.15 * target_vertices) {
    e *= std::sqrt(got / target_vertices);
    result = remesh(mesh, e, sharp);
  }
  return result;
}

struct Repairs {
  bool self_intersections = false;
  size_t degenerate_faces = 0;
};

// Closed, no self-intersection, no face volseg would refuse, outward: what is
// wrong when that cannot be had, else "".
std::string make_valid(Mesh& mesh, const std::string& src, Repairs& r) {
  std::vector<Mesh::Halfedge_index> borders;
  PMP::extract_boundary_cycles(mesh, std::back_inserter(borders));
  if (!borders.empty()) return src + ": still " + std::to_string(borders.size()) + " holes";
  // Coarse remeshing of thin features (armadillo's ears) and the filled
  // holes of the dragon can leave a few intersecting faces: CGAL repairs
  // them locally (smoothing or re-filling the faces involved).
  if (PMP::does_self_intersect(mesh)) {
    PMP::experimental::remove_self_intersections(mesh, PMP::parameters::preserve_genus(true));
    mesh.collect_garbage();
    r.self_intersections = true;
    if (PMP::does_self_intersect(mesh)) return src + ": the result self-intersects";
  }
  // volseg refuses faces below 1e-14 x diagonal^2; leave a margin of 100.
  const CGAL::Bbox_3 box = PMP::bbox(mesh);
  const double diag2 = CGAL::square(box.xmax() - box.xmin()) + CGAL::square(box.ymax() - box.ymin()) +
                       CGAL::square(box.zmax() - box.zmin());
  const double min_area = 1e-12 * diag2;
  r.degenerate_faces = fix_degenerate_faces(mesh, min_area);
  if (const size_t left = faces_below(mesh, min_area).size(); left > 0)
    return src + ": " + std::to_string(left) + " faces of (near) zero area are left";
  if (r.degenerate_faces > 0 && PMP::does_self_intersect(mesh))
    return src + ": the result self-intersects after fixing degenerate faces";
  if (PMP::volume(mesh) < 0) PMP::reverse_face_orientations(mesh);
  return {};
}

// One JSON line on stdout: what was done and what came out.
void print_summary(Mesh& mesh, const PrepareArgs& a, size_t source_vertices, int holes, size_t sharp,
                   const Repairs& r) {
  const long V = static_cast<long>(mesh.number_of_vertices());
  const long E = static_cast<long>(mesh.number_of_edges());
  const long F = static_cast<long>(mesh.number_of_faces());
  auto fccmap = mesh.add_property_map<Mesh::Face_index, std::size_t>("f:cc", 0).first;
  const long components = static_cast<long>(PMP::connected_components(mesh, fccmap));
  // Euler characteristic V - E + F = 2 (components - genus) for closed surfaces.
  const long genus = components - (V - E + F) / 2;
  std::printf(
      "{\"source\": \"%s\", \"source_vertices\": %zu, \"holes_filled\": %d, \"remeshed\": %s, "
      "\"self_intersections_repaired\": %s, \"degenerate_faces_fixed\": %zu, \"sharp_edges\": %zu, "
      "\"vertices\": %ld, \"faces\": %ld, \"components\": %ld, \"genus\": %ld, \"size_mm\": %g, "
      "\"volume_mm3\": %.6g}\n",
      a.src.c_str(), source_vertices, holes, a.do_remesh ? "true" : "false",
      r.self_intersections ? "true" : "false", r.degenerate_faces, sharp, V, F, components, genus, a.size_mm,
      static_cast<double>(PMP::volume(mesh)));
}

}  // namespace

int main(int argc, char** argv) {
  PrepareArgs a;
  if (auto rc = parse_args(argc, argv, a)) return *rc;
  try {
    Mesh mesh;
    if (!CGAL::IO::read_OFF(a.src, mesh) || mesh.is_empty())
      return fail("cannot read " + a.src + " as a polygon mesh");
    if (!CGAL::is_triangle_mesh(mesh)) PMP::triangulate_faces(mesh);
    const size_t source_vertices = mesh.number_of_vertices();
    const int holes = fill_holes(mesh);
    normalize(mesh, a.size_mm);
    size_t sharp = 0;
    if (a.do_remesh) mesh = remesh_to(mesh, a.target_vertices, sharp);
    Repairs repairs;
    if (std::string wrong = make_valid(mesh, a.src, repairs); !wrong.empty()) return fail(wrong);
    std::ofstream os(a.out);
    os << std::setprecision(17);
    if (!os || !CGAL::IO::write_OFF(os, mesh)) return fail("cannot write " + a.out);
    print_summary(mesh, a, source_vertices, holes, sharp, repairs);
    return 0;
  } catch (const std::exception& e) {
    return fail(a.src + ": CGAL: " + e.what());
  }
}
