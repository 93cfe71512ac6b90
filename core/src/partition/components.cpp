#include "partition/components.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <utility>

namespace volseg::detail {
namespace {

// Blocks of consecutive tets searched side by side; a fixed count, so the
// work does not depend on the threads (the result never does).
constexpr uint32_t kBlocks = 8;

// One block's components of its own tets: seeds ascending (each its
// component's smallest tet), and the faces to tets of later blocks that a
// component continues through.
struct BlockComponents {
  std::vector<uint32_t> seed, size, fixed;
  std::vector<std::pair<uint32_t, uint32_t>> cross;  // (t, nb): nb > t, in a later block, same region
};

void search_block(const TetMesh& m, const TetTopology& topo, const std::vector<uint32_t>& reg, uint32_t lo,
                  uint32_t hi, std::vector<uint32_t>& local, BlockComponents& b) {
  std::vector<uint32_t> stack;
  for (uint32_t seed = lo; seed < hi; ++seed) {
    if (local[seed] != kNoRegion) continue;
    const uint32_t id = static_cast<uint32_t>(b.seed.size());
    uint32_t size = 0, fixed = 0;
    local[seed] = id;
    stack.assign(1, seed);
    while (!stack.empty()) {
      const uint32_t t = stack.back();
      stack.pop_back();
      ++size;
      fixed += topo.fixed[t] != kNoRegion;
      for (int f = 0; f < 4; ++f) {
        const int32_t nb = m.neighbors[t][f];
        if (nb < 0 || reg[nb] != reg[seed]) continue;
        const uint32_t u = static_cast<uint32_t>(nb);
        if (u < lo || u >= hi) {
          if (u > t) b.cross.push_back({t, u});
        } else if (local[u] == kNoRegion) {
          local[u] = id;
          stack.push_back(u);
        }
      }
    }
    b.seed.push_back(seed);
    b.size.push_back(size);
    b.fixed.push_back(fixed);
  }
}

uint32_t find_root(std::vector<uint32_t>& parent, uint32_t i) {
  while (parent[i] != i) i = parent[i] = parent[parent[i]];
  return i;
}

}  // namespace

void compute_components(const TetMesh& m, const TetTopology& topo, const std::vector<uint32_t>& reg,
                        Components& c) {
  const uint32_t nt = static_cast<uint32_t>(m.tets.size());
  const uint32_t step = std::max(1u, (nt + kBlocks - 1) / kBlocks);
  std::vector<uint32_t>& local = c.of_tet;  // a block's component of each tet, then the global one
  local.assign(nt, kNoRegion);
  std::vector<BlockComponents> blocks(kBlocks);
  tbb::parallel_for(uint32_t(0), kBlocks, [&](uint32_t b) {
    search_block(m, topo, reg, std::min(nt, b * step), std::min(nt, (b + 1) * step), local, blocks[b]);
  });
  // The blocks' components in block order are in the order of their seeds:
  // joined across blocks, each set's root is the one with the smallest seed,
  // which is the component's smallest tet, as a serial search numbers them.
  std::vector<uint32_t> offset(kBlocks + 1, 0);
  for (uint32_t b = 0; b < kBlocks; ++b) offset[b + 1] = offset[b] + static_cast<uint32_t>(blocks[b].seed.size());
  auto global = [&](uint32_t t) { return offset[t / step] + local[t]; };
  std::vector<uint32_t> parent(offset.back());
  for (uint32_t i = 0; i < parent.size(); ++i) parent[i] = i;
  for (const BlockComponents& b : blocks)
    for (auto [t, u] : b.cross) {
      const uint32_t x = find_root(parent, global(t)), y = find_root(parent, global(u));
      if (x != y) parent[std::max(x, y)] = std::min(x, y);
    }
  c.region.clear();
  c.size.clear();
  c.fixed_count.clear();
  c.first_tet.clear();
  std::vector<uint32_t> id(parent.size());
  for (uint32_t b = 0, i = 0; b < kBlocks; ++b) {
    for (uint32_t k = 0; k < blocks[b].seed.size(); ++k, ++i) {
      const uint32_t root = find_root(parent, i);
      if (root == i) {
        id[i] = c.count();
        c.region.push_back(reg[blocks[b].seed[k]]);
        c.first_tet.push_back(blocks[b].seed[k]);
        c.size.push_back(0);
        c.fixed_count.push_back(0);
      } else {
        id[i] = id[root];  // root < i: numbered already
      }
      c.size[id[i]] += blocks[b].size[k];
      c.fixed_count[id[i]] += blocks[b].fixed[k];
    }
  }
  tbb::parallel_for(tbb::blocked_range<uint32_t>(0, nt, 16384), [&](const tbb::blocked_range<uint32_t>& r) {
    for (uint32_t t = r.begin(); t != r.end(); ++t) local[t] = id[global(t)];
  });
  c.start.assign(c.count() + 1, 0);
  for (uint32_t t = 0; t < nt; ++t) ++c.start[c.of_tet[t] + 1];
  for (uint32_t i = 0; i < c.count(); ++i) c.start[i + 1] += c.start[i];
  c.tets.resize(nt);
  std::vector<uint32_t> fill(c.start.begin(), c.start.end() - 1);
  for (uint32_t t = 0; t < nt; ++t) c.tets[fill[c.of_tet[t]]++] = t;
}

}  // namespace volseg::detail
