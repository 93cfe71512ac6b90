#include "volseg/paint.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <queue>
#include <unordered_map>
#include <utility>
#include <vector>

namespace volseg {
namespace {

Vec3 centroid(const TriMesh& m, size_t f) {
  Vec3 c{0, 0, 0};
  for (uint32_t v : m.triangles[f])
    for (int k = 0; k < 3; ++k) c[k] += m.positions[v][k] / 3.0;
  return c;
}

double dist(const Vec3& a, const Vec3& b) {
  return std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                   (a[2] - b[2]) * (a[2] - b[2]));
}

// Faces sharing an edge, as CSR.
struct FaceGraph {
  std::vector<uint32_t> offsets, targets;
  std::vector<double> weights;
};

FaceGraph face_graph(const TriMesh& m, const std::vector<Vec3>& centers) {
  std::unordered_map<uint64_t, uint32_t> first;
  first.reserve(m.triangles.size() * 2);
  std::vector<std::pair<uint32_t, uint32_t>> pairs;
  for (uint32_t f = 0; f < m.triangles.size(); ++f)
    for (int k = 0; k < 3; ++k) {
      uint32_t a = m.triangles[f][k], b = m.triangles[f][(k + 1) % 3];
      uint64_t key = (static_cast<uint64_t>(std::min(a, b)) << 32) | std::max(a, b);
      auto [it, inserted] = first.emplace(key, f);
      if (!inserted) pairs.emplace_back(it->second, f);
    }
  FaceGraph g;
  g.offsets.assign(m.triangles.size() + 1, 0);
  for (auto [a, b] : pairs) g.offsets[a + 1]++, g.offsets[b + 1]++;
  std::partial_sum(g.offsets.begin(), g.offsets.end(), g.offsets.begin());
  g.targets.resize(g.offsets.back());
  g.weights.resize(g.offsets.back());
  std::vector<uint32_t> fill(g.offsets.begin(), g.offsets.end() - 1);
  for (auto [a, b] : pairs) {
    double w = dist(centers[a], centers[b]);
    g.targets[fill[a]] = b, g.weights[fill[a]++] = w;
    g.targets[fill[b]] = a, g.weights[fill[b]++] = w;
  }
  return g;
}

// Multi-source Dijkstra; dist/owner updated in place from the new seed.
void grow(const FaceGraph& g, uint32_t seed, uint32_t label, std::vector<double>& d,
          std::vector<uint32_t>& owner) {
  using Item = std::pair<double, uint32_t>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> queue;
  d[seed] = 0;
  owner[seed] = label;
  queue.push({0, seed});
  while (!queue.empty()) {
    auto [du, u] = queue.top();
    queue.pop();
    if (du > d[u]) continue;
    for (uint32_t e = g.offsets[u]; e < g.offsets[u + 1]; ++e) {
      uint32_t v = g.targets[e];
      double dv = du + g.weights[e];
      if (dv < d[v]) {
        d[v] = dv;
        owner[v] = label;
        queue.push({dv, v});
      }
    }
  }
}

}  // namespace

AttributedMesh paint(TriMesh mesh, const PaintOptions& options) {
  const size_t nf = mesh.triangles.size();
  const uint32_t k = std::max<uint32_t>(1, options.labels);
  std::vector<Vec3> centers(nf);
  for (size_t f = 0; f < nf; ++f) centers[f] = centroid(mesh, f);
  mesh.face_labels.assign(nf, 0);

  if (nf > 0 && options.method == PaintMethod::kHeightBands) {
    const int axis = std::clamp(options.axis, 0, 2);
    std::vector<uint32_t> order(nf);
    std::iota(order.begin(), order.end(), 0u);
    std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) {
      return centers[a][axis] < centers[b][axis];
    });
    for (size_t i = 0; i < nf; ++i)
      mesh.face_labels[order[i]] = static_cast<uint32_t>(i * k / nf);
  } else if (nf > 0) {
    FaceGraph g = face_graph(mesh, centers);
    std::vector<double> d(nf, std::numeric_limits<double>::infinity());
    std::vector<uint32_t> owner(nf, 0);
    uint32_t seed = 0;
    for (uint32_t f = 1; f < nf; ++f)
      if (centers[f][2] > centers[seed][2]) seed = f;
    for (uint32_t label = 0; label < k; ++label) {
      grow(g, seed, label, d, owner);
      // Next seed: the farthest reached face; unreached faces (other components) first.
      uint32_t next = 0;
      for (uint32_t f = 1; f < nf; ++f)
        if (d[f] > d[next]) next = f;
      if (d[next] == 0) break;  // fewer faces than labels
      seed = next;
    }
    mesh.face_labels = std::move(owner);
  }

  AttributedMesh out{std::move(mesh), {}};
  for (uint32_t l : used_labels(out.mesh))
    out.palette.entries.push_back({l, "patch " + std::to_string(l), default_color(l + 1)});
  return out;
}

}  // namespace volseg
