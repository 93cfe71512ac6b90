#include "volseg/parts.h"

#include "tet_edit/plane_cut.h"
#include "detail/first_where.h"
#include "detail/rebuild_parts.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <unordered_map>

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

namespace volseg {
namespace {

constexpr uint32_t kNone = 0xFFFFFFFFu;

std::string face_name(size_t tet, int local) {
  return "tet " + std::to_string(tet) + " face " + std::to_string(local);
}

double tri_area(const std::vector<Vec3>& p, const Tri& t) {
  const Vec3 &a = p[t[0]], &b = p[t[1]], &c = p[t[2]];
  double ux = b[0] - a[0], uy = b[1] - a[1], uz = b[2] - a[2];
  double vx = c[0] - a[0], vy = c[1] - a[1], vz = c[2] - a[2];
  double nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
  return 0.5 * std::sqrt(nx * nx + ny * ny + nz * nz);
}

// Volumes and areas from the current positions.
void measure(Part& part) {
  part.volume_mm3 = signed_volume(part.mesh);
  part.outer_area_mm2 = part.interface_area_mm2 = 0;
  for (size_t f = 0; f < part.mesh.triangles.size(); ++f) {
    double a = tri_area(part.mesh.positions, part.mesh.triangles[f]);
    (part.face_neighbor[f] < 0 ? part.outer_area_mm2 : part.interface_area_mm2) += a;
  }
}

void measure(Interface& iface, const std::vector<Vec3>& positions) {
  iface.area_mm2 = 0;
  for (const Tri& t : iface.triangles) iface.area_mm2 += tri_area(positions, t);
}

// Input consistency; every index used later is checked here once.
// mutual_neighbors: also that neighbours list each other back and share the
// face (random access across the mesh: the costly part of the check).
Status check_inputs(const TetMesh& m, const std::vector<uint32_t>& tet_region,
                    const std::vector<uint32_t>& region_label,
                    tet_edit::BoundaryIndex& boundary_of, bool mutual_neighbors) {
  const size_t nt = m.tets.size(), nv = m.positions.size();
  if (tet_region.size() != nt) {
    return make_error(ErrorCode::kInvalidOption,
                      "tet_region has " + std::to_string(tet_region.size()) +
                          " entries for " + std::to_string(nt) + " tets");
  }
  if (m.neighbors.size() != nt) {
    return make_error(ErrorCode::kInternal, "tet mesh has " + std::to_string(m.neighbors.size()) +
                                                " neighbour entries for " + std::to_string(nt) +
                                                " tets");
  }
  // Per tet; in parallel, and the first bad tet (the lowest index, whatever
  // the thread count) is the one described.
  auto check_tet = [&](size_t t) -> Status {
    if (tet_region[t] >= region_label.size()) {
      return make_error(ErrorCode::kInvalidOption,
                        "tet " + std::to_string(t) + " has region " +
                            std::to_string(tet_region[t]) + " but region_label has " +
                            std::to_string(region_label.size()) + " entries");
    }
    for (int k = 0; k < 4; ++k) {
      if (m.tets[t][k] >= nv) {
        return make_error(ErrorCode::kInternal, "tet " + std::to_string(t) + " refers to vertex " +
                                                    std::to_string(m.tets[t][k]) + " of " +
                                                    std::to_string(nv));
      }
      int32_t n = m.neighbors[t][k];
      if (n < -1 || n >= static_cast<int64_t>(nt)) {
        return make_error(ErrorCode::kInternal,
                          face_name(t, k) + " has neighbour " + std::to_string(n));
      }
      if (n >= 0 && mutual_neighbors) {
        const auto& back = m.neighbors[static_cast<size_t>(n)];
        if (std::find(back.begin(), back.end(), static_cast<int32_t>(t)) == back.end()) {
          return make_error(ErrorCode::kInternal, face_name(t, k) + " has neighbour tet " +
                                                      std::to_string(n) +
                                                      ", which does not list it back");
        }
        const auto& other = m.tets[static_cast<size_t>(n)];
        for (int q = 0; q < 3; ++q) {
          if (std::find(other.begin(), other.end(), m.tets[t][kTetFace[k][q]]) == other.end()) {
            return make_error(ErrorCode::kInternal, face_name(t, k) + " has neighbour tet " +
                                                        std::to_string(n) +
                                                        ", which does not contain the face");
          }
        }
      }
    }
    return {};
  };
  const size_t first_bad = detail::first_where(nt, [&](size_t t) { return !check_tet(t).ok(); });
  if (first_bad < nt) return check_tet(first_bad);
  for (size_t i = 0; i < m.boundary.size(); ++i) {
    const BoundaryFace& bf = m.boundary[i];
    if (bf.tet >= nt || bf.local > 3) {
      return make_error(ErrorCode::kInternal,
                        "boundary face " + std::to_string(i) + " names " +
                            face_name(bf.tet, bf.local) + " of " + std::to_string(nt) + " tets");
    }
    if (m.neighbors[bf.tet][bf.local] != -1) {
      return make_error(ErrorCode::kInternal,
                        "boundary face " + std::to_string(i) + " (" +
                            face_name(bf.tet, bf.local) + ") has a neighbour tet");
    }
  }
  // Each tet's records as a list (a head per tet, not a slot per face: a
  // quarter of the memory to clear, on every rebuild of stage 4), in record
  // order; a face named by two records is an error.
  boundary_of.reset(m);
  for (size_t i = 0; i < m.boundary.size(); ++i) {
    const BoundaryFace& bf = m.boundary[i];
    for (uint32_t r = boundary_of.head[bf.tet]; r < i; r = boundary_of.next[r]) {
      if (m.boundary[r].local == bf.local) {
        return make_error(ErrorCode::kInternal, "boundary faces " + std::to_string(r) + " and " +
                                                    std::to_string(i) + " are both " +
                                                    face_name(bf.tet, bf.local));
      }
    }
  }
  return {};
}

// Regions with tets, in id order, become parts 0..P-1 of `out` (the positions
// copied beside the pass over the tets); returns each region's part, kNone
// for a region without tets.
std::vector<uint32_t> number_parts(const TetMesh& m, const std::vector<uint32_t>& tet_region,
                                   const std::vector<uint32_t>& region_label, PartSet& out) {
  std::vector<uint32_t> part_of_region(region_label.size(), kNone);
  tbb::parallel_invoke([&] { out.positions = m.positions; },
                       [&] {
                         for (uint32_t r : tet_region) part_of_region[r] = 0;
                       });
  for (uint32_t r = 0; r < region_label.size(); ++r) {
    if (part_of_region[r] == kNone) continue;
    part_of_region[r] = static_cast<uint32_t>(out.parts.size());
    Part& p = out.parts.emplace_back();
    p.index = part_of_region[r];
    p.region = r;
    p.label = region_label[r];
  }
  return part_of_region;
}

// One block of tets' faces: per part its outer and interface faces, and the
// interface triangles, in tet order.
struct FaceBlock {
  struct Faces {
    std::vector<Tri> triangles;
    std::vector<uint32_t> labels, input, tet;
    std::vector<int32_t> neighbor;
  };
  std::vector<Faces> by_part;
  std::vector<std::pair<uint64_t, Tri>> interface;  // (a << 32 | b, triangle), a < b
  size_t error_tet = kNone;  // the first tet with a face that has no neighbour and no record
  int error_face = 0;
};
constexpr size_t kFaceBlock = 1 << 15;

struct FaceSource {
  const TetMesh& m;
  const std::vector<uint32_t>& tet_region;
  const std::vector<uint32_t>& part_of_region;
  const tet_edit::BoundaryIndex& boundary_of;
  const PartSet& out;
};

// Lists the faces of tets [begin, end) where their part ends into blk; stops
// at a face with neither a neighbour nor a boundary record.
void collect_faces(const FaceSource& src, size_t begin, size_t end, FaceBlock& blk) {
  const TetMesh& m = src.m;
  blk.by_part.resize(src.out.parts.size());
  for (size_t t = begin; t < end; ++t) {
    const uint32_t a = src.part_of_region[src.tet_region[t]];
    FaceBlock::Faces& f = blk.by_part[a];
    for (int k = 0; k < 4; ++k) {
      const int32_t n = m.neighbors[t][k];
      uint32_t b = kNone;
      if (n >= 0) {
        b = src.part_of_region[src.tet_region[static_cast<size_t>(n)]];
        if (b == a) continue;
      }
      // kTetFace is counter-clockwise seen from outside the tet, so from outside the part.
      const Tri tri{m.tets[t][kTetFace[k][0]], m.tets[t][kTetFace[k][1]], m.tets[t][kTetFace[k][2]]};
      if (b == kNone) {
        uint32_t rec = kNone;
        src.boundary_of.for_each(static_cast<uint32_t>(t), [&](uint32_t r) {
          if (m.boundary[r].local == k) rec = r;
        });
        if (rec == kNone) {
          blk.error_tet = t, blk.error_face = k;
          return;
        }
        f.labels.push_back(m.boundary[rec].label);
        f.neighbor.push_back(-1);
        f.input.push_back(m.boundary[rec].input_face);
      } else {
        f.labels.push_back(src.out.parts[a].label);
        f.neighbor.push_back(static_cast<int32_t>(b));
        f.input.push_back(kNoInputFace);
        // recorded once, from the lower part, oriented outward from it
        if (a < b) blk.interface.emplace_back((uint64_t{a} << 32) | b, tri);
      }
      f.triangles.push_back(tri);
      f.tet.push_back(static_cast<uint32_t>(t));
    }
  }
}

// Each part's face lists, the blocks joined in order (parts side by side).
void join_part_faces(const std::vector<FaceBlock>& blocks, PartSet& out) {
  tbb::parallel_for(size_t{0}, out.parts.size(), [&](size_t i) {
    Part& p = out.parts[i];
    size_t count = 0;
    for (const FaceBlock& blk : blocks) count += blk.by_part[i].triangles.size();
    p.mesh.triangles.reserve(count);
    p.mesh.face_labels.reserve(count);
    p.face_neighbor.reserve(count);
    p.face_input.reserve(count);
    p.face_tet.reserve(count);
    for (const FaceBlock& blk : blocks) {
      const FaceBlock::Faces& f = blk.by_part[i];
      p.mesh.triangles.insert(p.mesh.triangles.end(), f.triangles.begin(), f.triangles.end());
      p.mesh.face_labels.insert(p.mesh.face_labels.end(), f.labels.begin(), f.labels.end());
      p.face_neighbor.insert(p.face_neighbor.end(), f.neighbor.begin(), f.neighbor.end());
      p.face_input.insert(p.face_input.end(), f.input.begin(), f.input.end());
      p.face_tet.insert(p.face_tet.end(), f.tet.begin(), f.tet.end());
    }
  });
}

// The interfaces, one per pair of parts in (a, b) order, their triangles in
// tet order.
void join_interfaces(const std::vector<FaceBlock>& blocks, PartSet& out) {
  std::unordered_map<uint64_t, uint32_t> iface_of_pair;  // (a << 32 | b) -> index
  for (const FaceBlock& blk : blocks)
    for (const auto& [key, tri] : blk.interface) {
      auto [it, inserted] = iface_of_pair.try_emplace(key, static_cast<uint32_t>(out.interfaces.size()));
      if (inserted) out.interfaces.push_back(Interface{static_cast<uint32_t>(key >> 32), static_cast<uint32_t>(key), {}, 0});
      out.interfaces[it->second].triangles.push_back(tri);
    }
  std::sort(out.interfaces.begin(), out.interfaces.end(), [](const Interface& x, const Interface& y) {
    return x.a != y.a ? x.a < y.a : x.b < y.b;
  });
}

// Local vertices in order of first use, parts side by side; each thread's
// `local` is reset after each part, so the work stays linear in the number
// of faces. Measures each part.
void localize_vertices(const TetMesh& m, PartSet& out) {
  tbb::enumerable_thread_specific<std::vector<uint32_t>> locals(
      [&] { return std::vector<uint32_t>(m.positions.size(), kNone); });
  tbb::parallel_for(size_t{0}, out.parts.size(), [&](size_t i) {
    std::vector<uint32_t>& local = locals.local();
    Part& p = out.parts[i];
    for (Tri& tri : p.mesh.triangles) {
      for (uint32_t& v : tri) {
        if (local[v] == kNone) {
          local[v] = static_cast<uint32_t>(p.global_vertex.size());
          p.global_vertex.push_back(v);
        }
        v = local[v];
      }
    }
    p.mesh.positions.reserve(p.global_vertex.size());
    for (uint32_t g : p.global_vertex) {
      p.mesh.positions.push_back(m.positions[g]);
      local[g] = kNone;
    }
    measure(p);
  });
}

Result<PartSet> build_parts(const TetMesh& m, const std::vector<uint32_t>& tet_region,
                            const std::vector<uint32_t>& region_label, Context& ctx,
                            bool check_neighbors) {
  tet_edit::BoundaryIndex boundary_of;
  if (Status s = check_inputs(m, tet_region, region_label, boundary_of, check_neighbors); !s)
    return s.error();
  PartSet out;
  const std::vector<uint32_t> part_of_region = number_parts(m, tet_region, region_label, out);

  // The faces, in blocks of tets side by side, joined in order, so every
  // list is what one pass over the tets gives.
  const size_t nt = m.tets.size();
  std::vector<FaceBlock> blocks((nt + kFaceBlock - 1) / kFaceBlock);
  if (Status s = ctx.check(); !s) return s.error();
  const FaceSource src{m, tet_region, part_of_region, boundary_of, out};
  tbb::parallel_for(size_t{0}, blocks.size(), [&](size_t bi) {
    collect_faces(src, bi * kFaceBlock, std::min(nt, (bi + 1) * kFaceBlock), blocks[bi]);
  });
  if (Status s = ctx.check(); !s) return s.error();
  for (const FaceBlock& blk : blocks)
    if (blk.error_tet != kNone)
      return make_error(ErrorCode::kInternal,
                        face_name(blk.error_tet, blk.error_face) + " has no neighbour and no boundary record");
  ctx.progress("parts", 0.8);
  join_part_faces(blocks, out);
  join_interfaces(blocks, out);
  blocks.clear();
  localize_vertices(m, out);
  if (Status s = ctx.check(); !s) return s.error();
  ctx.progress("parts", 1.0);
  for (Interface& iface : out.interfaces) measure(iface, out.positions);
  return out;
}

}  // namespace

Result<PartSet> extract_parts(const TetMesh& m, const std::vector<uint32_t>& tet_region,
                              const std::vector<uint32_t>& region_label, Context& ctx) {
  return build_parts(m, tet_region, region_label, ctx, true);
}

namespace detail {
Result<PartSet> rebuild_parts(const TetMesh& m, const std::vector<uint32_t>& tet_region,
                              const std::vector<uint32_t>& region_label, Context& ctx) {
  return build_parts(m, tet_region, region_label, ctx, false);
}
}  // namespace detail

Status update_positions(PartSet& set, const std::vector<Vec3>& new_positions) {
  if (new_positions.size() != set.positions.size()) {
    return make_error(ErrorCode::kInvalidOption,
                      "update_positions: " + std::to_string(new_positions.size()) +
                          " positions for a part set with " +
                          std::to_string(set.positions.size()) + " vertices");
  }
  for (const Part& p : set.parts) {
    for (uint32_t g : p.global_vertex) {
      if (g >= new_positions.size()) {
        return make_error(ErrorCode::kInternal, "part " + std::to_string(p.index) +
                                                    " refers to global vertex " +
                                                    std::to_string(g));
      }
    }
  }
  for (const Interface& iface : set.interfaces)
    for (const Tri& t : iface.triangles)
      for (uint32_t g : t)
        if (g >= new_positions.size()) {
          return make_error(ErrorCode::kInternal, "interface " + std::to_string(iface.a) + "-" +
                                                      std::to_string(iface.b) +
                                                      " refers to global vertex " +
                                                      std::to_string(g));
        }
  // Only what moved is measured again (stage 4 moves a few hundred vertices
  // of a million-tet mesh at a time); the measures are a function of the
  // positions, so the result is the same as measuring everything.
  std::vector<char> moved(new_positions.size(), 0);
  for (size_t v = 0; v < new_positions.size(); ++v) moved[v] = set.positions[v] != new_positions[v];
  set.positions = new_positions;
  for (Part& p : set.parts) {
    bool changed = p.mesh.positions.size() != p.global_vertex.size();
    p.mesh.positions.resize(p.global_vertex.size());
    for (size_t i = 0; i < p.global_vertex.size(); ++i) {
      const Vec3& x = new_positions[p.global_vertex[i]];
      if (p.mesh.positions[i] != x) p.mesh.positions[i] = x, changed = true;
    }
    if (changed) measure(p);
  }
  for (Interface& iface : set.interfaces) {
    bool changed = false;
    for (const Tri& t : iface.triangles)
      changed = changed || moved[t[0]] || moved[t[1]] || moved[t[2]];
    if (changed) measure(iface, set.positions);
  }
  return {};
}

}  // namespace volseg
