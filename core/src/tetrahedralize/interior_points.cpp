#include "tetrahedralize/interior_points.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <string>

#include "detail/triangle_tree.h"

namespace volseg::tetra {
namespace {

using detail::triangle_tree::K;
using detail::triangle_tree::Tree;
using detail::triangle_tree::Triangles;

uint64_t splitmix(uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

// A number in [-1, 1) from the seed, a lattice site and an axis.
double hashed(uint64_t seed, int64_t i, int64_t j, int64_t k, int sub, int axis) {
  uint64_t h = splitmix(seed ^ static_cast<uint64_t>(axis + 4 * sub));
  h = splitmix(h ^ static_cast<uint64_t>(i));
  h = splitmix(h ^ static_cast<uint64_t>(j));
  h = splitmix(h ^ static_cast<uint64_t>(k));
  return static_cast<double>(h >> 11) * 0x1.0p-52 - 1;
}

struct Box {
  Vec3 lo{INFINITY, INFINITY, INFINITY}, hi{-INFINITY, -INFINITY, -INFINITY};
};

class Lattice {
 public:
  explicit Lattice(const TriMesh& s) {
    tris_.reserve(s.triangles.size());
    for (const Tri& t : s.triangles) {
      auto p = [&](int c) {
        const Vec3& v = s.positions[t[c]];
        for (int k = 0; k < 3; ++k)
          box_.lo[k] = std::min(box_.lo[k], v[k]), box_.hi[k] = std::max(box_.hi[k], v[k]);
        return K::Point_3(v[0], v[1], v[2]);
      };
      tris_.emplace_back(p(0), p(1), p(2));
    }
    tree_.insert(tris_.begin(), tris_.end());
    tree_.build();
    tree_.accelerate_distance_queries();
  }

  Result<InteriorPoints> run(const InteriorPointsOptions& o, Context& ctx, size_t max_points) {
    const double h = o.spacing_mm;
    if (!(h > 0) || !std::isfinite(h))
      return make_error(ErrorCode::kInvalidOption,
                        "interior points: spacing " + std::to_string(h) + " mm is not positive");
    double sites = 2;
    for (int k = 0; k < 3; ++k) sites *= (box_.hi[k] - box_.lo[k]) / h + 1;
    if (!(sites <= static_cast<double>(max_points)))
      return make_error(ErrorCode::kInvalidOption, "interior points: spacing " + std::to_string(h) +
                                                       " mm gives " + std::to_string(sites) +
                                                       " lattice sites, over " +
                                                       std::to_string(max_points));
    InteriorPoints out;
    out.spacing_mm = h;
    out.clearance_mm = o.clearance * std::sqrt(3.0) / 2 * h;
    // The lattice's origin: an offset no input coordinate shares (CAD faces
    // sit on round numbers), so a column meets no vertical face in its plane.
    const double shift = 0.5 * (hashed(o.seed, 0, 0, 0, 2, 0) + 1);
    for (int sub = 0; sub < 2; ++sub) {
      const double off = shift * h + 0.5 * h * sub;
      const int64_t ni = static_cast<int64_t>(std::floor((box_.hi[0] - box_.lo[0] - off) / h)) + 1;
      const int64_t nj = static_cast<int64_t>(std::floor((box_.hi[1] - box_.lo[1] - off) / h)) + 1;
      for (int64_t i = 0; i < ni; ++i) {
        if (Status st = ctx.check(); !st.ok()) return st.error();
        for (int64_t j = 0; j < nj; ++j)
          column(o, i, j, sub, box_.lo[0] + off + h * i, box_.lo[1] + off + h * j, off, out);
      }
    }
    return out;
  }

 private:
  // Where the vertical line through (x, y) crosses the surface, sorted; false
  // when that is ambiguous (an odd count: the line grazed an edge or a vertex).
  bool crossings(double x, double y, std::vector<double>& z) {
    z.clear();
    hits_.clear();
    const K::Ray_3 ray(K::Point_3(x, y, box_.lo[2] - 1), K::Vector_3(0, 0, 1));
    tree_.all_intersected_primitives(ray, std::back_inserter(hits_));
    for (auto it : hits_) {
      const K::Triangle_3& t = *it;
      const K::Point_3 a = t[0], b = t[1], c = t[2];
      const double d = (b.x() - a.x()) * (c.y() - a.y()) - (c.x() - a.x()) * (b.y() - a.y());
      if (std::abs(d) < 1e-300) continue;  // a vertical face: the line passes it by
      const double u = ((x - a.x()) * (c.y() - a.y()) - (c.x() - a.x()) * (y - a.y())) / d;
      const double v = ((b.x() - a.x()) * (y - a.y()) - (x - a.x()) * (b.y() - a.y())) / d;
      z.push_back(a.z() + u * (b.z() - a.z()) + v * (c.z() - a.z()));
    }
    std::sort(z.begin(), z.end());
    const double tol = 1e-9 * (box_.hi[2] - box_.lo[2] + 1);
    z.erase(std::unique(z.begin(), z.end(), [tol](double p, double q) { return q - p < tol; }),
            z.end());
    return z.size() % 2 == 0;
  }

  void column(const InteriorPointsOptions& o, int64_t i, int64_t j, int sub, double x, double y,
              double off, InteriorPoints& out) {
    if (!crossings(x, y, z_)) return;
    const double h = out.spacing_mm, clear2 = out.clearance_mm * out.clearance_mm;
    const double jit = o.jitter * h;
    for (size_t c = 0; c + 1 < z_.size(); c += 2) {  // inside between crossings 2c and 2c+1
      const double z0 = box_.lo[2] + off;
      for (int64_t k = static_cast<int64_t>(std::ceil((z_[c] - z0) / h));; ++k) {
        const double z = z0 + h * k;
        if (z >= z_[c + 1]) break;
        // The jitter moves a point by at most sqrt(3) jit, under the
        // clearance: a point that far from the surface is on the same side.
        const double p[3] = {x + jit * hashed(o.seed, i, j, k, sub, 0),
                             y + jit * hashed(o.seed, i, j, k, sub, 1),
                             z + jit * hashed(o.seed, i, j, k, sub, 2)};
        if (tree_.squared_distance(K::Point_3(p[0], p[1], p[2])) < clear2) continue;
        out.xyz.insert(out.xyz.end(), p, p + 3);
      }
    }
  }

  Triangles tris_;
  Tree tree_;
  Box box_;
  std::vector<Triangles::const_iterator> hits_;
  std::vector<double> z_;
};

Status check_options(const InteriorPointsOptions& o) {
  if (!(o.jitter >= 0) || !(o.clearance > 2 * o.jitter))
    return make_error(ErrorCode::kInvalidOption, "interior points: the jitter (" +
                                                     std::to_string(o.jitter) +
                                                     ") must be under half the clearance (" +
                                                     std::to_string(o.clearance) + ")");
  return {};
}

}  // namespace

Result<InteriorPoints> interior_points(const TriMesh& surface, const InteriorPointsOptions& o,
                                       Context& ctx, size_t max_points) {
  if (Status st = check_options(o); !st.ok()) return st.error();
  Lattice lattice(surface);
  return lattice.run(o, ctx, max_points);
}

Result<InteriorPoints> interior_points_for_count(const TriMesh& surface, size_t count,
                                                 double volume_mm3, InteriorPointsOptions o,
                                                 Context& ctx) {
  if (count == 0 || !(volume_mm3 > 0))
    return make_error(ErrorCode::kInvalidOption, "interior points: no count or no volume");
  if (Status st = check_options(o); !st.ok()) return st.error();
  Lattice lattice(surface);
  o.spacing_mm = std::cbrt(2 * volume_mm3 / static_cast<double>(count));
  const size_t max_sites = std::max<size_t>(64 * count, 1'000'000);
  Result<InteriorPoints> best = make_error(ErrorCode::kInternal, "interior points: none made");
  for (int round = 0; round < 5; ++round) {
    Result<InteriorPoints> got = lattice.run(o, ctx, max_sites);
    if (!got.ok()) return best.ok() ? std::move(best) : std::move(got);
    const double n = static_cast<double>(got->count());
    const double miss = std::abs(n / static_cast<double>(count) - 1);
    const bool better =
        !best.ok() ||
        miss < std::abs(static_cast<double>(best->count()) / static_cast<double>(count) - 1);
    if (better) best = std::move(got);
    if (miss <= kCountSlack) break;
    // None: the solid is thinner than the clearance at this spacing.
    o.spacing_mm *= n > 0 ? std::cbrt(n / static_cast<double>(count)) : 0.5;
  }
  return best;
}

}  // namespace volseg::tetra
