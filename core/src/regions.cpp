#include "volseg/regions.h"

#include <algorithm>
#include <string>
#include <tuple>
#include <utility>

namespace volseg {
namespace {

constexpr int64_t kOpen = -1;  // edge with no face across (open mesh)

// Faces around each vertex, compressed rows.
struct VertexFaces {
  std::vector<uint32_t> start, faces;
  void build(const TriMesh& m) {
    start.assign(m.num_vertices() + 1, 0);
    for (const Tri& t : m.triangles)
      for (uint32_t v : t) ++start[v + 1];
    for (size_t v = 0; v < m.num_vertices(); ++v) start[v + 1] += start[v];
    faces.resize(start.back());
    std::vector<uint32_t> fill(start.begin(), start.end() - 1);
    for (uint32_t f = 0; f < m.num_faces(); ++f)
      for (uint32_t v : m.triangles[f]) faces[fill[v]++] = f;
  }
};

int index_in(const Tri& t, uint32_t v) {
  return t[0] == v ? 0 : t[1] == v ? 1 : t[2] == v ? 2 : -1;
}

constexpr uint32_t kUnset = 0xFFFFFFFFu;

Status check_input(const TriMesh& m) {
  const size_t nf = m.num_faces();
  if (nf == 0) return make_error(ErrorCode::kNoFaces, "find_regions: the mesh has no faces");
  if (m.face_labels.size() != nf) {
    return make_error(ErrorCode::kParseError,
                      "find_regions: " + std::to_string(m.face_labels.size()) +
                          " face labels for " + std::to_string(nf) + " faces");
  }
  for (size_t f = 0; f < nf; ++f) {
    for (uint32_t v : m.triangles[f]) {
      if (v >= m.num_vertices()) {
        return make_error(ErrorCode::kIndexOutOfRange,
                          "find_regions: face " + std::to_string(f) + " refers to vertex " +
                              std::to_string(v) + " of " + std::to_string(m.num_vertices()));
      }
    }
  }
  return {};
}

// across[3f+i]: the face on the other side of edge i = (t[i], t[i+1]) of face f.
Result<std::vector<int64_t>> faces_across(const TriMesh& m, const VertexFaces& vf) {
  const size_t nf = m.num_faces();
  std::vector<int64_t> across(3 * nf, kOpen);
  for (uint32_t f = 0; f < nf; ++f) {
    const Tri& t = m.triangles[f];
    for (int i = 0; i < 3; ++i) {
      const uint32_t a = t[i], b = t[(i + 1) % 3];
      int found = 0;
      for (uint32_t k = vf.start[a]; k < vf.start[a + 1]; ++k) {
        const uint32_t g = vf.faces[k];
        if (g == f) continue;
        const int ia = index_in(m.triangles[g], a);
        const uint32_t next = m.triangles[g][(ia + 1) % 3], prev = m.triangles[g][(ia + 2) % 3];
        if (next != b && prev != b) continue;
        if (next == b) {
          return make_error(ErrorCode::kInconsistentOrientation,
                            "find_regions: faces " + std::to_string(f) + " and " +
                                std::to_string(g) + " both use edge (" + std::to_string(a) + "," +
                                std::to_string(b) + ") in the same direction");
        }
        across[3 * f + i] = g;
        ++found;
      }
      if (found > 1) {
        return make_error(ErrorCode::kNonManifoldEdge,
                          "find_regions: edge (" + std::to_string(a) + "," + std::to_string(b) +
                              ") is shared by " + std::to_string(found + 1) + " faces, first " +
                              std::to_string(f));
      }
    }
  }
  return across;
}

// Regions: faces of one label connected across edges, each with its area.
void flood_regions(const TriMesh& m, const std::vector<int64_t>& across, Regions& out) {
  const size_t nf = m.num_faces();
  out.face_region.assign(nf, kUnset);
  std::vector<uint32_t> queue;
  for (uint32_t seed = 0; seed < nf; ++seed) {
    if (out.face_region[seed] != kUnset) continue;
    Region r;
    r.id = static_cast<uint32_t>(out.regions.size());
    r.label = m.face_labels[seed];
    queue.assign(1, seed);
    out.face_region[seed] = r.id;
    for (size_t q = 0; q < queue.size(); ++q) {
      const uint32_t f = queue[q];
      for (int i = 0; i < 3; ++i) {
        const int64_t g = across[3 * f + i];
        if (g == kOpen || out.face_region[g] != kUnset || m.face_labels[g] != r.label) continue;
        out.face_region[g] = r.id;
        queue.push_back(static_cast<uint32_t>(g));
      }
    }
    r.faces = queue;
    std::sort(r.faces.begin(), r.faces.end());
    for (uint32_t f : r.faces) r.area += triangle_area(m, f);
    out.regions.push_back(std::move(r));
  }
}

// Boundary loops: a half-edge (f, i) is on the boundary when the face across
// belongs to another region (or there is none).
class LoopTracer {
 public:
  LoopTracer(const TriMesh& m, const VertexFaces& vf, const std::vector<int64_t>& across,
             Regions& out)
      : m_(m), vf_(vf), across_(across), out_(out), used_(3 * m.num_faces(), 0) {}

  Status trace(Region& r) {
    for (uint32_t f0 : r.faces) {
      for (int i0 = 0; i0 < 3; ++i0) {
        if (used_[3 * f0 + i0] || !on_boundary(f0, i0)) continue;
        auto loop = follow(r, f0, i0);
        if (!loop) return loop.error();
        r.loops.push_back(std::move(loop.value()));
      }
    }
    return {};
  }

 private:
  bool on_boundary(uint32_t f, int i) const {
    const int64_t g = across_[3 * f + i];
    return g == kOpen || out_.face_region[g] != out_.face_region[f];
  }

  // The loop through boundary half-edge (f0, i0), its vertices in order.
  Result<std::vector<uint32_t>> follow(const Region& r, uint32_t f0, int i0) {
    std::vector<uint32_t> loop;
    uint32_t f = f0;
    int i = i0;
    for (;;) {
      used_[3 * f + i] = 1;
      const Tri& t = m_.triangles[f];
      loop.push_back(t[i]);
      const uint32_t b = t[(i + 1) % 3];
      auto next = next_half_edge(r, f, i, b);
      if (!next) return next.error();
      std::tie(f, i) = next.value();
      if (f == f0 && i == i0) return loop;
      if (used_[3 * f + i]) {
        return make_error(ErrorCode::kNonManifoldVertex,
                          "find_regions: boundary loop of region " + std::to_string(r.id) +
                              " runs into itself at vertex " + std::to_string(b));
      }
    }
  }

  // The boundary half-edge of r leaving b after (f, i). Turn around b through
  // the faces on the other side (the complement) until the region is reached
  // again: where several loops share b (a region touching itself, or holes
  // touching each other) each loop then follows one neighbouring patch, as
  // that patch's own loop does. An open edge (never on a validated mesh)
  // falls back to turning inside the region's own fan.
  Result<std::pair<uint32_t, int>> next_half_edge(const Region& r, uint32_t f, int i,
                                                  uint32_t b) const {
    const uint32_t valence = vf_.start[b + 1] - vf_.start[b];
    uint32_t steps = 0;
    for (int64_t h = across_[3 * f + i]; h != kOpen && steps <= valence; ++steps) {
      const uint32_t hf = static_cast<uint32_t>(h);
      const int pb = index_in(m_.triangles[hf], b);
      if (out_.face_region[hf] == r.id) return std::make_pair(hf, pb);
      h = across_[3 * hf + (pb + 2) % 3];
    }
    uint32_t g = f;
    int j = (i + 1) % 3;
    steps = 0;
    while (!on_boundary(g, j)) {
      g = static_cast<uint32_t>(across_[3 * g + j]);
      j = index_in(m_.triangles[g], b);
      if (++steps > valence) {
        return make_error(ErrorCode::kNonManifoldVertex,
                          "find_regions: the faces around vertex " + std::to_string(b) +
                              " do not form a fan (region " + std::to_string(r.id) + ")");
      }
    }
    return std::make_pair(g, j);
  }

  const TriMesh& m_;
  const VertexFaces& vf_;
  const std::vector<int64_t>& across_;
  Regions& out_;
  std::vector<uint8_t> used_;
};

}  // namespace

Result<Regions> find_regions(const TriMesh& m) {
  if (auto ok = check_input(m); !ok) return ok.error();
  VertexFaces vf;
  vf.build(m);
  auto across = faces_across(m, vf);
  if (!across) return across.error();
  Regions out;
  flood_regions(m, across.value(), out);
  LoopTracer tracer(m, vf, across.value(), out);
  for (Region& r : out.regions) {
    if (auto ok = tracer.trace(r); !ok) return ok.error();
  }
  return out;
}

}  // namespace volseg
