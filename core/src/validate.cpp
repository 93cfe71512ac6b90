// Input validation (see validate.h). Topology runs on one sorted array of
// half-edge records (3F entries, O(F log F)) and union-find over faces and
// corners; the geometric tests that need CGAL are in detail/validate_cgal.cpp.
#include "volseg/validate.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <unordered_set>
#include <utility>

#include "detail/validate_cgal.h"

namespace volseg {
namespace {

constexpr size_t kCheckEvery = size_t{1} << 16;  // loop iterations between ctx.check()

std::string count_of(uint64_t n, const char* one, const char* many) {
  return std::to_string(n) + " " + (n == 1 ? one : many);
}

// ": a, b" when every offender is listed, ", first: a, b, ..." otherwise.
std::string listing(const std::vector<std::string>& items, uint64_t count) {
  std::string s = items.size() < count ? ", first: " : ": ";
  for (size_t i = 0; i < items.size(); ++i) s += (i ? ", " : "") + items[i];
  if (items.size() < count) s += ", ...";
  return s;
}

std::string fmt_double(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", x);
  return buf;
}

std::string tri_str(const Tri& t) {
  return "(" + std::to_string(t[0]) + "," + std::to_string(t[1]) + "," + std::to_string(t[2]) + ")";
}

std::string edge_str(uint32_t a, uint32_t b) {
  return "(" + std::to_string(a) + "," + std::to_string(b) + ")";
}

struct UnionFind {
  std::vector<uint32_t> parent;
  explicit UnionFind(size_t n) : parent(n) { std::iota(parent.begin(), parent.end(), 0u); }
  uint32_t find(uint32_t x) {
    while (parent[x] != x) {
      parent[x] = parent[parent[x]];  // path halving
      x = parent[x];
    }
    return x;
  }
  void unite(uint32_t a, uint32_t b) {
    a = find(a);
    b = find(b);
    if (a != b) (a < b ? parent[b] : parent[a]) = std::min(a, b);  // lowest index is root
  }
};

// One face corner's edge, t[c] -> t[c+1], keyed by its unordered vertex pair.
struct HalfEdgeRec {
  uint64_t key;  // (min << 32) | max
  uint32_t face;
  uint8_t corner;
  bool reversed;  // t[c] > t[c+1]
};

class Validator {
 public:
  Validator(TriMesh& mesh, const ValidateOptions& options, Context& ctx, ValidationReport& report)
      : m_(mesh), opt_(options), ctx_(ctx), report_(report) {}

  void run() {
    ctx_.progress("validate", 0);
    if (!check_options() || !check_counts() || !check_indices_and_coordinates()) return;
    ctx_.progress("validate", 0.05);
    if (!check_labels()) return;
    bool repeated = false, zero_area = false;
    if (!check_degenerate(repeated, zero_area)) return;
    // Edges made of a repeated index are not edges: topology would be noise.
    if (repeated) return;
    ctx_.progress("validate", 0.1);
    if (!check_topology()) return;
    ctx_.progress("validate", 0.3);
    // CGAL reports flat triangles as self-intersections; components and volumes
    // need a closed oriented surface.
    if (zero_area || !closed_) return;
    if (!check_geometry()) return;
    check_single_label();
    if (!report_.ok()) return;  // e.g. too many labels: the geometry was still checked
    orient_components();
    ctx_.progress("validate", 1);
  }

 private:
  // False (and the report holds only the cancellation) when the job must stop.
  bool still_running(size_t i) {
    if (i % kCheckEvery != 0) return true;
    return still_running();
  }
  bool still_running() {
    Status s = ctx_.check();
    if (s.ok()) return true;
    stop(s.error());
    return false;
  }
  void stop(const Error& e) {
    // The checks did not finish: earlier findings are incomplete, report only why.
    report_.problems.clear();
    report_.warnings.clear();
    report_.problems.push_back({e.code, e.message, 0, {}});
  }

  size_t distinct_labels_ = 0;

  void add(ErrorCode code, std::string message, uint64_t count, std::vector<uint64_t> where) {
    report_.problems.push_back({code, std::move(message), count, std::move(where)});
  }

  bool check_options() {
    if (opt_.max_labels == 0) {
      add(ErrorCode::kInvalidOption, "max_labels must be at least 1", 0, {});
      return false;
    }
    if (!(opt_.degenerate_area_rel >= 0) || !std::isfinite(opt_.degenerate_area_rel)) {
      add(ErrorCode::kInvalidOption,
          "degenerate_area_rel must be finite and >= 0, got " + fmt_double(opt_.degenerate_area_rel),
          0, {});
      return false;
    }
    return true;
  }

  // 1. Faces exist and each has a label.
  bool check_counts() {
    const size_t nf = m_.num_faces();
    if (nf == 0) {
      add(ErrorCode::kNoFaces,
          "the mesh has no faces (" + count_of(m_.num_vertices(), "vertex", "vertices") + ")", 0,
          {});
      return false;
    }
    if (m_.face_labels.size() != nf) {
      add(ErrorCode::kParseError,
          "face_labels has " + std::to_string(m_.face_labels.size()) + " entries for " +
              count_of(nf, "face", "faces"),
          0, {});
      return false;
    }
    // Corners are indexed 3f+c in 32 bits.
    if (nf > std::numeric_limits<uint32_t>::max() / 3 ||
        m_.num_vertices() > std::numeric_limits<uint32_t>::max()) {
      add(ErrorCode::kTooLarge, count_of(nf, "face", "faces") + " is more than validate handles", 0,
          {});
      return false;
    }
    return true;
  }

  // 2. Every index names a vertex; every vertex is finite (unreferenced ones
  // too: later stages hand all positions to TetGen).
  bool check_indices_and_coordinates() {
    const size_t nv = m_.num_vertices();
    uint64_t bad_faces = 0;
    std::vector<uint64_t> where;
    std::vector<std::string> items;
    for (size_t f = 0; f < m_.num_faces(); ++f) {
      if (!still_running(f)) return false;
      const Tri& t = m_.triangles[f];
      if (t[0] < nv && t[1] < nv && t[2] < nv) continue;
      if (++bad_faces <= opt_.max_listed) {
        where.push_back(f);
        items.push_back("face " + std::to_string(f) + " " + tri_str(t));
      }
    }
    if (bad_faces) {
      add(ErrorCode::kIndexOutOfRange,
          count_of(bad_faces, "face refers", "faces refer") + " to vertices that do not exist (" +
              count_of(nv, "vertex", "vertices") + ")" + listing(items, bad_faces),
          bad_faces, std::move(where));
    }
    uint64_t bad_vertices = 0;
    where.clear();
    items.clear();
    for (size_t v = 0; v < nv; ++v) {
      if (!still_running(v)) return false;
      const Vec3& p = m_.positions[v];
      if (std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2])) continue;
      if (++bad_vertices <= opt_.max_listed) {
        where.push_back(v);
        items.push_back("vertex " + std::to_string(v) + " (" + fmt_double(p[0]) + ", " +
                        fmt_double(p[1]) + ", " + fmt_double(p[2]) + ")");
      }
    }
    if (bad_vertices) {
      add(ErrorCode::kNonFiniteVertex,
          count_of(bad_vertices, "vertex has", "vertices have") + " non-finite coordinates" +
              listing(items, bad_vertices),
          bad_vertices, std::move(where));
    }
    return bad_faces == 0 && bad_vertices == 0;
  }

  // 3. Label count. Does not stop the geometric checks.
  bool check_labels() {
    std::unordered_set<uint32_t> seen;
    std::vector<uint64_t> where;
    std::vector<std::string> items;
    for (size_t f = 0; f < m_.num_faces(); ++f) {
      if (!still_running(f)) return false;
      uint32_t l = m_.face_labels[f];
      if (!seen.insert(l).second || seen.size() <= opt_.max_labels) continue;
      if (where.size() < opt_.max_listed) {
        where.push_back(f);
        items.push_back("label " + std::to_string(l) + " in face " + std::to_string(f));
      }
    }
    distinct_labels_ = seen.size();
    if (seen.size() > opt_.max_labels) {
      uint64_t over = seen.size() - opt_.max_labels;
      std::string head = count_of(seen.size(), "distinct face label", "distinct face labels") +
                         ", more than the limit of " + std::to_string(opt_.max_labels) +
                         "; labels over the limit (by first use)";
      add(ErrorCode::kTooManyLabels, head + listing(items, over), over, std::move(where));
    }
    return true;
  }

  // After the geometry: one label leaves nothing to segment (a file without
  // labels reads as one), unless allowed.
  void check_single_label() {
    if (distinct_labels_ != 1 || opt_.allow_single_label) return;
    const uint32_t l = m_.face_labels.empty() ? 0 : m_.face_labels[0];
    add(ErrorCode::kSingleLabel,
        "nothing to segment: every face has label " + std::to_string(l) +
            ", and a segmentation needs at least two (a file without labels reads as one: STL, or PLY, "
            "OFF and Draco without a label attribute or face colours; docs/formats.md lists ways to add "
            "them); --allow-single-label (service option validate.allow_single_label) accepts it as one part",
        1, {0});
  }

  // 4. Repeated index, or area below degenerate_area_rel × diagonal².
  bool check_degenerate(bool& repeated, bool& zero_area) {
    const double diag = bounding_box(m_.positions).diagonal();
    const double min_double_area = 2 * opt_.degenerate_area_rel * diag * diag;
    uint64_t count = 0;
    std::vector<uint64_t> where;
    std::vector<std::string> items;
    for (size_t f = 0; f < m_.num_faces(); ++f) {
      if (!still_running(f)) return false;
      const Tri& t = m_.triangles[f];
      std::string why;
      if (t[0] == t[1] || t[1] == t[2] || t[2] == t[0]) {
        repeated = true;
        why = "repeats a vertex";
      } else {
        const Vec3 &a = m_.positions[t[0]], &b = m_.positions[t[1]], &c = m_.positions[t[2]];
        double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
        double w[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
        double n[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2],
                       u[0] * w[1] - u[1] * w[0]};
        double double_area = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        // <= so that a zero threshold still rejects exactly flat faces.
        if (double_area > min_double_area) continue;
        zero_area = true;
        why = "area " + fmt_double(double_area / 2) + " mm^2";
      }
      if (++count <= opt_.max_listed) {
        where.push_back(f);
        items.push_back("face " + std::to_string(f) + " " + tri_str(t) + " " + why);
      }
    }
    if (count) {
      add(ErrorCode::kDegenerateFace,
          count_of(count, "face is", "faces are") +
              " degenerate (zero area or a repeated vertex; area threshold " +
              fmt_double(min_double_area / 2) + " mm^2)" + listing(items, count),
          count, std::move(where));
    }
    return true;
  }

  // 5–7. Edges used once / more than twice, vertices with several fans,
  // edges traversed twice in the same direction.
  bool check_topology() {
    const size_t nf = m_.num_faces();
    std::vector<HalfEdgeRec> recs(3 * nf);
    for (uint32_t f = 0; f < nf; ++f) {
      if (!still_running(f)) return false;
      const Tri& t = m_.triangles[f];
      for (uint8_t c = 0; c < 3; ++c) {
        uint32_t a = t[c], b = t[(c + 1) % 3];
        uint64_t lo = std::min(a, b), hi = std::max(a, b);
        recs[3 * f + c] = {(lo << 32) | hi, f, c, a > b};
      }
    }
    if (!still_running()) return false;
    std::sort(recs.begin(), recs.end(), [](const HalfEdgeRec& x, const HalfEdgeRec& y) {
      if (x.key != y.key) return x.key < y.key;
      if (x.face != y.face) return x.face < y.face;
      return x.corner < y.corner;
    });
    if (!still_running()) return false;

    struct Open { uint32_t face; uint8_t corner; };
    struct Multi { uint32_t first_face; size_t begin, n; };
    struct Twice { uint32_t f1, f2; uint8_t c1; };
    std::vector<Open> open;
    std::vector<Multi> multi;
    std::vector<Twice> twice;
    UnionFind fans(3 * nf);  // corners joined across shared edges: one set per fan
    UnionFind comps(nf);
    corner_edge_.assign(3 * nf, 0);
    uint32_t edges = 0;
    for (size_t i = 0; i < recs.size();) {
      if (!still_running(i)) return false;
      size_t j = i + 1;
      while (j < recs.size() && recs[j].key == recs[i].key) ++j;
      for (size_t k = i; k < j; ++k) corner_edge_[3 * recs[k].face + recs[k].corner] = edges;
      ++edges;
      const size_t n = j - i;
      if (n == 1) {
        open.push_back({recs[i].face, recs[i].corner});
      } else if (n > 2) {
        multi.push_back({recs[i].face, i, n});
      } else {
        const HalfEdgeRec &r = recs[i], &s = recs[i + 1];
        if (r.reversed == s.reversed) twice.push_back({r.face, s.face, r.corner});
        // The corner holding the lower vertex is c when not reversed, else c+1.
        auto corner_of = [](const HalfEdgeRec& h, bool lower) {
          int pos = (h.reversed == lower) ? (h.corner + 1) % 3 : h.corner;
          return 3 * h.face + static_cast<uint32_t>(pos);
        };
        fans.unite(corner_of(r, true), corner_of(s, true));
        fans.unite(corner_of(r, false), corner_of(s, false));
        comps.unite(r.face, s.face);
      }
      i = j;
    }
    num_edges_ = edges;

    // 5. Open boundary, listed in face order.
    if (!open.empty()) {
      std::sort(open.begin(), open.end(), [](const Open& a, const Open& b) {
        return a.face != b.face ? a.face < b.face : a.corner < b.corner;
      });
      std::vector<uint64_t> where;
      std::vector<std::string> items;
      for (size_t k = 0; k < std::min(open.size(), opt_.max_listed); ++k) {
        const Tri& t = m_.triangles[open[k].face];
        uint32_t a = t[open[k].corner], b = t[(open[k].corner + 1) % 3];
        where.insert(where.end(), {a, b});
        items.push_back(edge_str(a, b) + " in face " + std::to_string(open[k].face));
      }
      std::string msg = count_of(open.size(), "edge is", "edges are") + " used by one face only" +
                        listing(items, open.size());
      if (open.size() == recs.size()) msg += " (every edge: a triangle soup? weld the vertices)";
      add(ErrorCode::kOpenBoundary, std::move(msg), open.size(), std::move(where));
    }
    // 5. Non-manifold edges, listed by their lowest face.
    if (!multi.empty()) {
      std::sort(multi.begin(), multi.end(),
                [](const Multi& a, const Multi& b) { return a.first_face < b.first_face; });
      std::vector<uint64_t> where;
      std::vector<std::string> items;
      for (size_t k = 0; k < std::min(multi.size(), opt_.max_listed); ++k) {
        const HalfEdgeRec& r = recs[multi[k].begin];
        uint32_t a = static_cast<uint32_t>(r.key >> 32), b = static_cast<uint32_t>(r.key);
        where.insert(where.end(), {a, b});
        std::string faces;
        for (size_t q = 0; q < std::min(multi[k].n, opt_.max_listed); ++q)
          faces += (q ? ", " : "") + std::to_string(recs[multi[k].begin + q].face);
        if (multi[k].n > opt_.max_listed) faces += ", ...";
        items.push_back(edge_str(a, b) + " in faces " + faces);
      }
      add(ErrorCode::kNonManifoldEdge,
          count_of(multi.size(), "edge is", "edges are") + " used by more than two faces" +
              listing(items, multi.size()),
          multi.size(), std::move(where));
    }
    // 6. Non-manifold vertices: fans are only defined when every edge has at
    // most two faces.
    bool vertices_ok = true;
    if (multi.empty()) {
      std::vector<uint32_t> fan_count(m_.num_vertices(), 0);
      for (uint32_t c = 0; c < 3 * nf; ++c) {
        if (!still_running(c)) return false;
        if (fans.find(c) == c) ++fan_count[m_.triangles[c / 3][c % 3]];
      }
      uint64_t count = 0;
      std::vector<uint64_t> where;
      std::vector<std::string> items;
      for (uint32_t v = 0; v < fan_count.size(); ++v) {
        if (fan_count[v] <= 1) continue;
        if (++count <= opt_.max_listed) {
          where.push_back(v);
          items.push_back("vertex " + std::to_string(v) + " (" + std::to_string(fan_count[v]) +
                          " fans)");
        }
      }
      if (count) {
        vertices_ok = false;
        add(ErrorCode::kNonManifoldVertex,
            count_of(count, "vertex is", "vertices are") +
                " shared by faces that form separate fans" + listing(items, count),
            count, std::move(where));
      }
    }
    // 7. Orientation, listed by the pair of faces.
    if (!twice.empty()) {
      std::sort(twice.begin(), twice.end(), [](const Twice& a, const Twice& b) {
        return a.f1 != b.f1 ? a.f1 < b.f1 : a.f2 < b.f2;
      });
      std::vector<uint64_t> where;
      std::vector<std::string> items;
      for (size_t k = 0; k < std::min(twice.size(), opt_.max_listed); ++k) {
        const Tri& t = m_.triangles[twice[k].f1];
        uint32_t a = t[twice[k].c1], b = t[(twice[k].c1 + 1) % 3];
        where.insert(where.end(), {a, b});
        items.push_back(edge_str(a, b) + " in faces " + std::to_string(twice[k].f1) + " and " +
                        std::to_string(twice[k].f2));
      }
      add(ErrorCode::kInconsistentOrientation,
          count_of(twice.size(), "edge is", "edges are") +
              " traversed twice in the same direction (neighbouring faces disagree on winding)" +
              listing(items, twice.size()),
          twice.size(), std::move(where));
    }
    closed_ = open.empty() && multi.empty() && vertices_ok && twice.empty();
    if (closed_) {
      // Components numbered by their lowest face: the root of union-find is
      // the lowest index, so first sight in face order gives ascending ids.
      face_component_.assign(nf, 0);
      std::vector<uint32_t> id_of_root(nf, std::numeric_limits<uint32_t>::max());
      for (uint32_t f = 0; f < nf; ++f) {
        uint32_t r = comps.find(f);
        if (id_of_root[r] == std::numeric_limits<uint32_t>::max()) {
          id_of_root[r] = static_cast<uint32_t>(component_faces_.size());
          component_first_face_.push_back(f);
          component_faces_.push_back(0);
        }
        face_component_[f] = id_of_root[r];
        ++component_faces_[id_of_root[r]];
      }
    }
    return true;
  }

  std::string component_str(uint32_t c) const {
    return "component " + std::to_string(c) + " (" +
           count_of(component_faces_[c], "face", "faces") + " from face " +
           std::to_string(component_first_face_[c]) + ")";
  }

  // 8–9. Self-intersections; nesting of components.
  //
  // Choice: several closed components are accepted only when they neither
  // intersect nor nest. Reason: a shell inside another is either a cavity
  // (inner shell facing inward) or a solid floating in a solid, and the two
  // cannot be told apart reliably once inward shells are auto-flipped (step
  // 10). Given both shells and no hole seed, TetGen fills the space between
  // them and keeps the inner shell as internal facets, so a cavity would come
  // out as material; supporting it would need hole seeds and parts with inner
  // boundaries. Rejecting with kNestedComponents is honest; disjoint shells
  // are independent solids and are fine. Test: one vertex of each component
  // against every component whose bounding box contains it (CGAL
  // Side_of_triangle_mesh, ray parity), which suffices as shells that do not
  // intersect are either wholly inside or wholly outside each other.
  bool check_geometry() {
    const uint32_t k = static_cast<uint32_t>(component_faces_.size());
    if (!opt_.check_self_intersections && k < 2) return true;
    detail::ClosedSurface surface{&m_, &corner_edge_, num_edges_, &face_component_, k};
    auto found = detail::check_geometry(surface, opt_.check_self_intersections, opt_.parallel,
                                        opt_.max_listed, ctx_);
    if (!found.ok()) {
      if (found.error().code == ErrorCode::kCancelled ||
          found.error().code == ErrorCode::kDeadlineExceeded) {
        stop(found.error());
      } else {
        add(found.error().code, found.error().message, 0, {});
      }
      return false;
    }
    const detail::GeometryFindings& g = *found;
    if (!g.collinear_faces.empty()) {
      std::vector<uint64_t> where;
      std::vector<std::string> items;
      for (size_t i = 0; i < std::min(g.collinear_faces.size(), opt_.max_listed); ++i) {
        uint32_t f = g.collinear_faces[i];
        where.push_back(f);
        items.push_back("face " + std::to_string(f) + " " + tri_str(m_.triangles[f]));
      }
      add(ErrorCode::kDegenerateFace,
          count_of(g.collinear_faces.size(), "face has", "faces have") +
              " exactly collinear corners" + listing(items, g.collinear_faces.size()),
          g.collinear_faces.size(), std::move(where));
    }
    if (g.intersecting_pairs) {
      std::vector<uint64_t> where;
      std::vector<std::string> items;
      for (auto [f, h] : g.first_pairs) {
        where.insert(where.end(), {f, h});
        items.push_back("(" + std::to_string(f) + "," + std::to_string(h) + ")");
      }
      add(ErrorCode::kSelfIntersection,
          count_of(g.intersecting_pairs, "pair of faces intersects", "pairs of faces intersect") +
              " (other than along shared edges or vertices)" +
              listing(items, g.intersecting_pairs),
          g.intersecting_pairs, std::move(where));
    }
    if (g.nested) {
      std::vector<uint64_t> where;
      std::vector<std::string> items;
      for (auto [inner, outer] : g.first_nested) {
        where.insert(where.end(), {inner, outer});
        items.push_back(component_str(inner) + " inside " + component_str(outer));
      }
      add(ErrorCode::kNestedComponents,
          count_of(g.nested, "component lies", "components lie") +
              " inside another (nested shells and cavities are not supported)" +
              listing(items, g.nested),
          g.nested, std::move(where));
    }
    return true;
  }

  // 10. Signed volume per component (divergence theorem, origin at one of its
  // own vertices for conditioning); inward components get reversed. A closed
  // component that encloses no volume (a triangle and its reverse, or any sheet
  // folded onto itself) is refused: its faces lie on each other, which the
  // self-intersection test would report, but admission may run without it.
  void orient_components() {
    const size_t k = component_faces_.size();
    std::vector<double> volume(k, 0), area(k, 0);
    std::vector<Vec3> origin(k);
    for (size_t c = 0; c < k; ++c)
      origin[c] = m_.positions[m_.triangles[component_first_face_[c]][0]];
    for (size_t f = 0; f < m_.num_faces(); ++f) {
      if (!still_running(f)) return;
      const uint32_t c = face_component_[f];
      const Vec3& o = origin[c];
      const Tri& t = m_.triangles[f];
      double p[3][3];
      for (int q = 0; q < 3; ++q)
        for (int d = 0; d < 3; ++d) p[q][d] = m_.positions[t[q]][d] - o[d];
      volume[c] += (p[0][0] * (p[1][1] * p[2][2] - p[1][2] * p[2][1]) -
                    p[0][1] * (p[1][0] * p[2][2] - p[1][2] * p[2][0]) +
                    p[0][2] * (p[1][0] * p[2][1] - p[1][1] * p[2][0])) /
                   6.0;
      area[c] += triangle_area(m_, f);
    }
    if (!refuse_flat_components(volume, area)) return;
    for (size_t f = 0; f < m_.num_faces(); ++f)
      if (volume[face_component_[f]] < 0) std::swap(m_.triangles[f][1], m_.triangles[f][2]);
    double total = 0;
    for (uint32_t c = 0; c < k; ++c) {
      total += std::fabs(volume[c]);
      if (volume[c] >= 0) continue;
      report_.flipped = true;
      std::string w = "component " + std::to_string(c) + " (" +
                      count_of(component_faces_[c], "face", "faces") +
                      ") was inward-oriented: flipped";
      ctx_.warn(w);
      report_.warnings.push_back(std::move(w));
    }
    report_.components = k;
    report_.volume_mm3 = total;
  }

  // |V| below 1e-9 A^1.5 (a sphere has 0.094, a 0.01 mm plate of 100 mm 3.5e-5):
  // nothing printable is that flat, so it is a sheet lying on itself.
  bool refuse_flat_components(const std::vector<double>& volume, const std::vector<double>& area) {
    std::vector<std::string> items;
    std::vector<uint64_t> where;
    for (uint32_t c = 0; c < volume.size(); ++c) {
      if (std::fabs(volume[c]) > 1e-9 * std::pow(area[c], 1.5)) continue;
      items.push_back(component_str(c) + " (volume " + fmt_double(volume[c]) + " mm^3, area " +
                      fmt_double(area[c]) + " mm^2)");
      where.push_back(component_first_face_[c]);
    }
    if (items.empty()) return true;
    const uint64_t n = items.size();
    add(ErrorCode::kSelfIntersection,
        count_of(n, "closed component encloses", "closed components enclose") +
            " no volume: its faces lie on top of each other" + listing(items, n),
        n, std::move(where));
    return false;
  }

  TriMesh& m_;
  const ValidateOptions& opt_;
  Context& ctx_;
  ValidationReport& report_;

  bool closed_ = false;
  std::vector<uint32_t> corner_edge_;      // #3F edge id per corner (check_topology)
  uint32_t num_edges_ = 0;
  std::vector<uint32_t> face_component_;   // #F, set when closed_
  std::vector<uint32_t> component_faces_;  // faces per component
  std::vector<uint32_t> component_first_face_;
};

}  // namespace

Error ValidationReport::first_error() const {
  if (problems.empty()) return make_error(ErrorCode::kInternal, "first_error() on a valid mesh");
  return make_error(problems.front().code, problems.front().message);
}

const ValidationProblem* ValidationReport::find(ErrorCode code) const {
  for (const auto& p : problems)
    if (p.code == code) return &p;
  return nullptr;
}

namespace {

// Problems --repair is meant for: without it, their message says so; with it,
// every remaining problem says it is what the repair left.
bool repairable(ErrorCode c) {
  return c == ErrorCode::kDegenerateFace || c == ErrorCode::kOpenBoundary || c == ErrorCode::kSelfIntersection ||
         c == ErrorCode::kNonManifoldEdge || c == ErrorCode::kNonManifoldVertex ||
         c == ErrorCode::kInconsistentOrientation;
}

}  // namespace

ValidationResult validate(AttributedMesh mesh, const ValidateOptions& options, Context& ctx) {
  ValidationResult result{std::move(mesh), {}};
  // Repair needs well-formed arrays; malformed ones are reported unrepaired.
  const TriMesh& in = result.mesh.mesh;
  const bool arrays_ok = in.face_labels.size() == in.triangles.size() &&
                         std::all_of(in.triangles.begin(), in.triangles.end(), [&](const Tri& t) {
                           return t[0] < in.positions.size() && t[1] < in.positions.size() && t[2] < in.positions.size();
                         });
  if (options.repair && arrays_ok && !in.triangles.empty()) {
    auto repaired = repair_mesh(result.mesh.mesh, options, result.report.repair, ctx);
    if (!repaired) {
      result.report.problems.push_back({repaired.error().code, repaired.error().message, 0, {}});
      return result;
    }
    result.mesh.mesh = std::move(*repaired);
  }
  Validator(result.mesh.mesh, options, ctx, result.report).run();
  for (auto& p : result.report.problems) {
    if (result.report.repair.ran)
      p.message = "after --repair (" + result.report.repair.summary() + "): " + p.message;
    else if (repairable(p.code))
      p.message += " (--repair, service option validate.repair, may fix this)";
  }
  if (result.report.repair.ran) {
    result.report.warnings.insert(result.report.warnings.begin(), result.report.repair.summary());
    ctx.warn(result.report.repair.summary());
  }
  return result;
}

}  // namespace volseg
