// Slicer paint: TriangleSelector strings decoded into leaves, and the leaves
// turned into one conforming mesh (see slicer_paint.h).
//
// The string is read from its last character to its first, one hex nibble
// each. Bits 0-1: split sides (0 leaf; 1, 2, 3 give 2, 3, 4 children). Bits
// 2-3: a leaf's state, or a split node's special side. A leaf whose bits 2-3
// are 3 reads one more nibble z: state z + 3, except z = 14, which reads two
// more nibbles lo, hi: state (lo | hi << 4) + 17. A split node's children
// follow depth first, the last child first.
#include "detail/slicer_paint.h"

#include <unordered_map>
#include <unordered_set>

namespace volseg::detail {
namespace {

class NibbleReader {
 public:
  explicit NibbleReader(std::string_view s) : s_(s), pos_(s.size()) {}
  Status next(int& out) {
    if (pos_ == 0) return make_error(ErrorCode::kParseError, "paint string '" + std::string(s_) + "' ends early");
    const char c = s_[--pos_];
    if (c >= '0' && c <= '9') out = c - '0';
    else if (c >= 'A' && c <= 'F') out = c - 'A' + 10;
    else if (c >= 'a' && c <= 'f') out = c - 'a' + 10;
    else return make_error(ErrorCode::kParseError, std::string("paint string has a character '") + c + "' that is not hex");
    return Status::Ok();
  }
  bool done() const { return pos_ == 0; }

 private:
  std::string_view s_;
  size_t pos_;
};

Status leaf_state(int code, NibbleReader& in, uint32_t& state) {
  if ((code & 0b1100) != 0b1100) {
    state = static_cast<uint32_t>(code >> 2);
    return Status::Ok();
  }
  int z = 0;
  if (Status s = in.next(z); !s) return s;
  if (z != 0b1110) {
    state = static_cast<uint32_t>(z + 3);
    return Status::Ok();
  }
  int lo = 0, hi = 0;
  if (Status s = in.next(lo); !s) return s;
  if (Status s = in.next(hi); !s) return s;
  state = static_cast<uint32_t>((lo | (hi << 4)) + 17);
  return Status::Ok();
}

Bary mid(const Bary& a, const Bary& b) { return {(a[0] + b[0]) / 2, (a[1] + b[1]) / 2, (a[2] + b[2]) / 2}; }

// The children of a split node, as PrusaSlicer's perform_split makes them from
// the corners rotated so the special side comes first.
std::vector<std::array<Bary, 3>> split_children(const std::array<Bary, 3>& c, int sides, int special) {
  const Bary& v0 = c[special % 3];
  const Bary& v1 = c[(special + 1) % 3];
  const Bary& v2 = c[(special + 2) % 3];
  switch (sides) {
    case 1: {
      const Bary m12 = mid(v1, v2);
      return {{v0, v1, m12}, {m12, v2, v0}};
    }
    case 2: {
      const Bary m01 = mid(v0, v1), m20 = mid(v2, v0);
      return {{v0, m01, m20}, {m01, v1, m20}, {v1, v2, m20}};
    }
    default: {
      const Bary m01 = mid(v0, v1), m12 = mid(v1, v2), m20 = mid(v2, v0);
      return {{v0, m01, m20}, {m01, v1, m12}, {m12, v2, m20}, {m01, m12, m20}};
    }
  }
}

Status decode_node(NibbleReader& in, const std::array<Bary, 3>& corners, int depth,
                   std::vector<PaintLeaf>& out) {
  int code = 0;
  if (Status s = in.next(code); !s) return s;
  const int sides = code & 0b11;
  if (sides == 0) {
    PaintLeaf leaf{corners, 0};
    if (Status s = leaf_state(code, in, leaf.state); !s) return s;
    out.push_back(leaf);
    return Status::Ok();
  }
  const int special = code >> 2;
  if (special > 2)
    return make_error(ErrorCode::kParseError, "paint string names special side " + std::to_string(special) +
                                                  " of a triangle (0-2)");
  if (depth >= kMaxPaintDepth)
    return make_error(ErrorCode::kParseError,
                      "paint subdivided deeper than " + std::to_string(kMaxPaintDepth) + " levels");
  const auto children = split_children(corners, sides, special);
  for (size_t i = children.size(); i-- > 0;)
    if (Status s = decode_node(in, children[i], depth + 1, out); !s) return s;
  return Status::Ok();
}

// A point of the refined mesh, independent of the triangle it was reached from:
// an input vertex, a point on an input edge (lower vertex id first, t toward
// the higher one), or a point inside input triangle `tri`.
struct PointKey {
  uint64_t a = 0, b = 0;
  int64_t u = 0, v = 0;
  bool operator==(const PointKey&) const = default;
};
struct PointKeyHash {
  size_t operator()(const PointKey& k) const {
    uint64_t h = k.a * 0x9E3779B97F4A7C15ull;
    h ^= (k.b + 0x632BE59BD9B4E019ull + (h << 6) + (h >> 2));
    h ^= (static_cast<uint64_t>(k.u) * 0xC2B2AE3D27D4EB4Full + (h << 6) + (h >> 2));
    h ^= (static_cast<uint64_t>(k.v) + 0x165667B19E3779F9ull + (h << 6) + (h >> 2));
    return static_cast<size_t>(h);
  }
};
constexpr uint64_t kInterior = ~uint64_t{0};

class Refiner {
 public:
  Refiner(const std::vector<Vec3>& positions, const std::vector<Tri>& triangles)
      : positions_(positions), triangles_(triangles) {
    out_.positions = positions;
  }

  // Vertex index of a leaf corner, creating the vertex on first sight.
  uint32_t vertex(size_t tri, const Bary& p) {
    PointKey k;
    int corner = -1;
    if (key(tri, p, k, corner)) return triangles_[tri][corner];
    auto [it, fresh] = index_.try_emplace(k, static_cast<uint32_t>(out_.positions.size()));
    if (fresh) {
      out_.positions.push_back(position(tri, p));
      if (k.b != kInterior) split_edges_.insert(edge_id(k.a, k.b));
    }
    return it->second;
  }

  bool edge_has_points(uint32_t a, uint32_t b) const {
    return split_edges_.count(edge_id(std::min(a, b), std::max(a, b))) > 0;
  }

  // Emits the leaf, split at every existing vertex inside its edges.
  void emit(size_t tri, const std::array<Bary, 3>& c, uint32_t state) {
    for (int e = 0; e < 3; ++e) {
      const Bary& a = c[e];
      const Bary& b = c[(e + 1) % 3];
      if (((a[0] + b[0]) | (a[1] + b[1]) | (a[2] + b[2])) & 1) continue;
      const Bary m = mid(a, b);
      PointKey k;
      int corner = -1;
      if (key(tri, m, k, corner)) continue;  // cannot happen: a midpoint is no corner
      if (!index_.count(k)) continue;
      const Bary& o = c[(e + 2) % 3];
      emit(tri, {a, m, o}, state);
      emit(tri, {m, b, o}, state);
      return;
    }
    out_.triangles.push_back({vertex(tri, c[0]), vertex(tri, c[1]), vertex(tri, c[2])});
    out_.states.push_back(state);
    out_.source.push_back(static_cast<uint32_t>(tri));
  }

  PaintedMesh& result() { return out_; }

 private:
  static uint64_t edge_id(uint64_t lo, uint64_t hi) { return (lo << 32) | hi; }

  // False with k set for a non-corner point; true with `corner` for a corner.
  bool key(size_t tri, const Bary& p, PointKey& k, int& corner) const {
    const int nonzero = (p[0] != 0) + (p[1] != 0) + (p[2] != 0);
    const Tri& t = triangles_[tri];
    if (nonzero == 1) {
      corner = p[0] != 0 ? 0 : p[1] != 0 ? 1 : 2;
      return true;
    }
    if (nonzero == 2) {
      const int i = p[0] == 0 ? 1 : 0;
      const int j = p[2] == 0 ? 1 : 2;
      uint32_t va = t[i], vb = t[j];
      int64_t toward_b = p[j];
      if (va > vb) {
        std::swap(va, vb);
        toward_b = p[i];
      }
      k = {va, vb, toward_b, 0};
      return false;
    }
    k = {static_cast<uint64_t>(tri), kInterior, p[1], p[2]};
    return false;
  }

  Vec3 position(size_t tri, const Bary& p) const {
    Vec3 out{0, 0, 0};
    for (int i = 0; i < 3; ++i) {
      const double w = static_cast<double>(p[i]) / static_cast<double>(kPaintScale);
      for (int d = 0; d < 3; ++d) out[d] += w * positions_[triangles_[tri][i]][d];
    }
    return out;
  }

  const std::vector<Vec3>& positions_;
  const std::vector<Tri>& triangles_;
  PaintedMesh out_;
  std::unordered_map<PointKey, uint32_t, PointKeyHash> index_;
  std::unordered_set<uint64_t> split_edges_;
};

const std::array<Bary, 3> kWhole{{{kPaintScale, 0, 0}, {0, kPaintScale, 0}, {0, 0, kPaintScale}}};

}  // namespace

Status decode_paint(std::string_view code, std::vector<PaintLeaf>& out) {
  out.clear();
  if (code.empty()) {
    out.push_back({kWhole, 0});
    return Status::Ok();
  }
  NibbleReader in(code);
  if (Status s = decode_node(in, kWhole, 0, out); !s) return s;
  if (!in.done())
    return make_error(ErrorCode::kParseError, "paint string '" + std::string(code) + "' has nibbles after its tree");
  return Status::Ok();
}

std::string encode_paint_state(uint32_t state) {
  static const char* kHex = "0123456789ABCDEF";
  if (state == 0) return {};
  if (state <= 2) return std::string(1, kHex[state << 2]);
  if (state <= 16) return std::string{kHex[state - 3], 'C'};
  const uint32_t v = (state - 17) & 0xFF;
  return std::string{kHex[v >> 4], kHex[v & 0xF], 'E', 'C'};
}

Result<PaintedMesh> split_painted(const std::vector<Vec3>& positions, const std::vector<Tri>& triangles,
                                  const std::function<std::string_view(size_t)>& paint,
                                  uint64_t max_faces) {
  auto too_many = [&] {
    return make_error(ErrorCode::kTooLarge,
                      "the painted triangles split into more than " + std::to_string(max_faces) + " triangles");
  };
  // Pass 1: each triangle's state, or its leaves when it is split (kept apart:
  // most triangles are whole); the leaves' corners become vertices.
  constexpr uint32_t kSplit = ~uint32_t{0};
  std::vector<uint32_t> state(triangles.size());
  std::vector<PaintLeaf> split_leaves, tmp;
  std::vector<std::pair<size_t, size_t>> split_at;  // (triangle, first leaf), ascending
  Refiner refiner(positions, triangles);
  uint64_t total = 0;
  for (size_t f = 0; f < triangles.size(); ++f) {
    if (Status s = decode_paint(paint(f), tmp); !s)
      return make_error(s.error().code, "triangle " + std::to_string(f) + ": " + s.error().message);
    total += tmp.size();
    if (total > max_faces) return too_many();
    if (tmp.size() == 1) {
      state[f] = tmp[0].state;
      continue;
    }
    state[f] = kSplit;
    split_at.emplace_back(f, split_leaves.size());
    for (const auto& leaf : tmp)
      for (const auto& c : leaf.corners) refiner.vertex(f, c);
    split_leaves.insert(split_leaves.end(), tmp.begin(), tmp.end());
  }
  split_at.emplace_back(triangles.size(), split_leaves.size());
  // Pass 2: the leaves, split where another leaf's vertex lies inside an edge.
  size_t next_split = 0;
  for (size_t f = 0; f < triangles.size(); ++f) {
    const Tri& t = triangles[f];
    if (state[f] == kSplit) {
      const size_t b = split_at[next_split].second, e = split_at[next_split + 1].second;
      ++next_split;
      for (size_t i = b; i < e; ++i) refiner.emit(f, split_leaves[i].corners, split_leaves[i].state);
    } else if (refiner.edge_has_points(t[0], t[1]) || refiner.edge_has_points(t[1], t[2]) ||
               refiner.edge_has_points(t[2], t[0])) {
      refiner.emit(f, kWhole, state[f]);
    } else {
      PaintedMesh& out = refiner.result();
      out.triangles.push_back(t);
      out.states.push_back(state[f]);
      out.source.push_back(static_cast<uint32_t>(f));
    }
    if (refiner.result().triangles.size() > max_faces) return too_many();
  }
  return std::move(refiner.result());
}

}  // namespace volseg::detail
