#include "volseg/mesh.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <unordered_map>

#include "detail/vec3_ops.h"

namespace volseg {
namespace {

struct Vec3Hash {
  size_t operator()(const Vec3& v) const {
    size_t h = 1469598103934665603ull;
    for (double d : v) {
      if (d == 0) d = 0;  // +0 and -0 weld together
      uint64_t bits;
      static_assert(sizeof(bits) == sizeof(d));
      std::memcpy(&bits, &d, sizeof d);
      h = (h ^ bits) * 1099511628211ull;
    }
    return h;
  }
};

}  // namespace

std::string to_hex(Rgba c) {
  char buf[10];
  std::snprintf(buf, sizeof buf, "#%02x%02x%02x%02x", c.r, c.g, c.b, c.a);
  return buf;
}

Rgba default_color(uint32_t i) {
  // A fixed qualitative palette, then golden-angle hues.
  static const Rgba kBase[] = {{230, 230, 230, 255}, {220, 50, 47, 255},  {38, 139, 210, 255},
                               {133, 153, 0, 255},   {181, 137, 0, 255},  {211, 54, 130, 255},
                               {42, 161, 152, 255},  {108, 113, 196, 255}, {203, 75, 22, 255}};
  constexpr uint32_t n = sizeof(kBase) / sizeof(kBase[0]);
  if (i < n) return kBase[i];
  double h = std::fmod(i * 137.50776, 360.0) / 60.0;
  double x = 1 - std::fabs(std::fmod(h, 2.0) - 1);
  double r = 0, g = 0, b = 0;
  switch (static_cast<int>(h)) {
    case 0: r = 1, g = x; break;
    case 1: r = x, g = 1; break;
    case 2: g = 1, b = x; break;
    case 3: g = x, b = 1; break;
    case 4: r = x, b = 1; break;
    default: r = 1, b = x; break;
  }
  auto q = [](double v) { return static_cast<uint8_t>(40 + v * 190); };
  return {q(r), q(g), q(b), 255};
}

const PaletteEntry* Palette::find(uint32_t label) const {
  for (const auto& e : entries)
    if (e.label == label) return &e;
  return nullptr;
}

PaletteEntry& Palette::ensure(uint32_t label) {
  for (auto& e : entries)
    if (e.label == label) return e;
  entries.push_back({label, "label " + std::to_string(label),
                     default_color(static_cast<uint32_t>(entries.size()))});
  return entries.back();
}

double BoundingBox::diagonal() const {
  Vec3 d = sub(max, min);
  return std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
}

BoundingBox bounding_box(const std::vector<Vec3>& positions) {
  BoundingBox box;
  if (positions.empty()) return box;
  box.min = box.max = positions[0];
  for (const auto& p : positions)
    for (int k = 0; k < 3; ++k) {
      box.min[k] = std::min(box.min[k], p[k]);
      box.max[k] = std::max(box.max[k], p[k]);
    }
  return box;
}

void scale_to_longest_side(std::vector<Vec3>& positions, double size_mm) {
  const BoundingBox box = bounding_box(positions);
  const double side = std::max({box.max[0] - box.min[0], box.max[1] - box.min[1],
                                box.max[2] - box.min[2]});
  if (!(side > 0)) return;
  for (Vec3& p : positions)
    for (int k = 0; k < 3; ++k) p[k] = (p[k] - box.min[k]) * size_mm / side;
}

double signed_volume(const TriMesh& mesh) {
  // Sum of signed tets against the centroid of the bounding box: translation
  // invariant in exact arithmetic, and better conditioned than the origin.
  BoundingBox box = bounding_box(mesh.positions);
  Vec3 o{(box.min[0] + box.max[0]) / 2, (box.min[1] + box.max[1]) / 2,
         (box.min[2] + box.max[2]) / 2};
  double v = 0;
  for (const auto& t : mesh.triangles) {
    Vec3 a = sub(mesh.positions[t[0]], o), b = sub(mesh.positions[t[1]], o),
         c = sub(mesh.positions[t[2]], o);
    Vec3 bc = cross(b, c);
    v += a[0] * bc[0] + a[1] * bc[1] + a[2] * bc[2];
  }
  return v / 6.0;
}

double triangle_area(const TriMesh& mesh, size_t face) {
  const auto& t = mesh.triangles[face];
  Vec3 n = cross(sub(mesh.positions[t[1]], mesh.positions[t[0]]),
                 sub(mesh.positions[t[2]], mesh.positions[t[0]]));
  return 0.5 * std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
}

double surface_area(const TriMesh& mesh) {
  double a = 0;
  for (size_t f = 0; f < mesh.triangles.size(); ++f) a += triangle_area(mesh, f);
  return a;
}

std::vector<uint32_t> used_labels(const TriMesh& mesh) {
  std::vector<uint32_t> labels(mesh.face_labels);
  std::sort(labels.begin(), labels.end());
  labels.erase(std::unique(labels.begin(), labels.end()), labels.end());
  return labels;
}

void weld_exact(TriMesh& mesh) {
  std::unordered_map<Vec3, uint32_t, Vec3Hash> index;
  index.reserve(mesh.positions.size());
  std::vector<uint32_t> remap(mesh.positions.size());
  std::vector<Vec3> welded;
  welded.reserve(mesh.positions.size());
  std::vector<char> used(mesh.positions.size(), 0);
  for (const auto& t : mesh.triangles)
    for (uint32_t v : t)
      if (v < used.size()) used[v] = 1;
  for (size_t i = 0; i < mesh.positions.size(); ++i) {
    if (!used[i]) continue;
    Vec3 p = mesh.positions[i];
    for (double& d : p)
      if (d == 0) d = 0;
    auto [it, inserted] = index.emplace(p, static_cast<uint32_t>(welded.size()));
    if (inserted) welded.push_back(mesh.positions[i]);
    remap[i] = it->second;
  }
  for (auto& t : mesh.triangles)
    for (uint32_t& v : t)
      if (v < remap.size()) v = remap[v];
  mesh.positions = std::move(welded);
}

void complete_palette(const TriMesh& mesh, Palette& palette) {
  for (uint32_t l : used_labels(mesh)) palette.ensure(l);
  std::sort(palette.entries.begin(), palette.entries.end(),
            [](const PaletteEntry& a, const PaletteEntry& b) { return a.label < b.label; });
}

}  // namespace volseg
