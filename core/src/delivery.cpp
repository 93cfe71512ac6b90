#include "volseg/delivery.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "detail/vec3_ops.h"
#include "volseg/verify.h"

namespace volseg {
namespace {

// Faces whose corners coincide by index (the reader welded them) or are
// collinear at the precision the file stores.
void count_degenerate(const TriMesh& m, DeliveredPart& out, size_t& first) {
  for (size_t f = 0; f < m.triangles.size(); ++f) {
    const Tri& t = m.triangles[f];
    bool bad = false;
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) {
      ++out.repeated_vertex_faces;
      bad = true;
    } else if (t[0] < m.positions.size() && t[1] < m.positions.size() &&
               t[2] < m.positions.size()) {
      const Vec3& a = m.positions[t[0]];
      const Vec3 n = cross(sub(m.positions[t[1]], a), sub(m.positions[t[2]], a));
      if (dot(n, n) == 0) {
        ++out.zero_area_faces;
        bad = true;
      }
    }
    if (bad && first == static_cast<size_t>(-1)) first = f;
  }
}

double min_angle_deg(const TriMesh& m, const Tri& t) {
  const double kPi = 3.14159265358979323846;
  double smallest = 180;
  for (int k = 0; k < 3; ++k) {
    const Vec3& p = m.positions[t[k]];
    const Vec3 u = sub(m.positions[t[(k + 1) % 3]], p), w = sub(m.positions[t[(k + 2) % 3]], p);
    smallest = std::min(smallest, std::atan2(norm(cross(u, w)), dot(u, w)) * 180 / kPi);
  }
  return smallest;
}

// Shortest edges and smallest angles: how close the mesh comes to the
// rounding that makes a face degenerate.
void count_features(const TriMesh& m, const DeliveryOptions& o, DeliveredPart& out) {
  out.min_edge_mm = m.triangles.empty() ? 0 : 1e300;
  out.min_angle_deg = m.triangles.empty() ? 0 : 180;
  for (const Tri& t : m.triangles) {
    if (t[0] >= m.positions.size() || t[1] >= m.positions.size() || t[2] >= m.positions.size())
      continue;
    for (int k = 0; k < 3; ++k) {
      const double lu = norm(sub(m.positions[t[(k + 1) % 3]], m.positions[t[k]]));
      out.min_edge_mm = std::min(out.min_edge_mm, lu);
      out.short_edges += lu < o.short_edge_mm;
    }
    const double smallest = min_angle_deg(m, t);
    out.min_angle_deg = std::min(out.min_angle_deg, smallest);
    out.small_angle_faces += smallest < o.small_angle_deg;
  }
}

// The part's outer faces that are their input triangle kept whole (the same
// three corners) and have a corner below the angle: needles of the model
// itself, which the outer surface has to keep.
size_t input_small_angle_faces(const Part& part, const TriMesh& input, double deg) {
  const TriMesh& m = part.mesh;
  size_t n = 0;
  for (size_t f = 0; f < m.triangles.size() && f < part.face_input.size(); ++f) {
    const uint32_t t = part.face_input[f];
    if (t == kNoInputFace || t >= input.triangles.size()) continue;
    const Tri& a = m.triangles[f];
    const Tri& b = input.triangles[t];
    auto on_input = [&](uint32_t v) {
      for (uint32_t w : b)
        if (m.positions[v] == input.positions[w]) return true;
      return false;
    };
    if (on_input(a[0]) && on_input(a[1]) && on_input(a[2]) && min_angle_deg(m, a) < deg) ++n;
  }
  return n;
}

void finish(DeliveryCheck& c, double input_volume, const DeliveryOptions& o) {
  c.input_volume_mm3 = input_volume;
  for (const DeliveredPart& p : c.parts) {
    c.volume_sum_mm3 += p.volume_mm3;
    if (!p.ok() && c.failed_parts++ == 0) c.message = p.message;
  }
  c.relative_volume_error =
      input_volume != 0 ? std::fabs(c.volume_sum_mm3 - input_volume) / std::fabs(input_volume)
                        : std::fabs(c.volume_sum_mm3);
  if (c.message.empty() && !(c.relative_volume_error <= o.volume_rel_tol)) {
    char buf[200];
    std::snprintf(buf, sizeof buf,
                  "the delivered parts' volumes add up to %.6g mm^3, the input's is %.6g mm^3 "
                  "(relative error %.3g > %.3g)",
                  c.volume_sum_mm3, input_volume, c.relative_volume_error, o.volume_rel_tol);
    c.message = buf;
  }
}

DeliveredPart unreadable(const std::string& file, const Part& part, const Error& e) {
  DeliveredPart p;
  p.file = file;
  p.expected_faces = part.mesh.num_faces();
  p.expected_vertices = part.mesh.num_vertices();
  p.message = file + ": cannot be read back: " + e.message;
  return p;
}

// Reads delivered part i with read(i) and checks it against parts[i].
template <class Read>
DeliveryCheck check_all(size_t n, const std::vector<std::string>& names,
                        const std::vector<Part>& parts, double input_volume,
                        const DeliveryOptions& options, Read read) {
  DeliveryCheck c;
  for (size_t i = 0; i < n && i < parts.size(); ++i) {
    const std::string name = i < names.size() ? names[i] : "part " + std::to_string(i);
    Result<AttributedMesh> mesh = read(i);
    c.parts.push_back(mesh ? check_delivered_mesh(mesh.value(), parts[i], name, options)
                           : unreadable(name, parts[i], mesh.error()));
  }
  finish(c, input_volume, options);
  if (n != parts.size() && c.message.empty())
    c.message = std::to_string(n) + " delivered parts for " + std::to_string(parts.size()) +
                " parts";
  return c;
}

}  // namespace

DeliveredPart check_delivered_mesh(const AttributedMesh& delivered, const Part& part,
                                   const std::string& file, const DeliveryOptions& options) {
  DeliveredPart out;
  out.file = file;
  const TriMesh& m = delivered.mesh;
  out.faces = m.num_faces();
  out.vertices = m.num_vertices();
  out.expected_faces = part.mesh.num_faces();
  out.expected_vertices = part.mesh.num_vertices();
  size_t first_degenerate = static_cast<size_t>(-1);
  count_degenerate(m, out, first_degenerate);
  count_features(m, options, out);
  if (options.input)
    out.input_small_angle_faces = std::min(
        out.small_angle_faces, input_small_angle_faces(part, *options.input, options.small_angle_deg));

  Part as_read;  // the delivered surface in check_part's terms
  as_read.index = part.index;
  as_read.region = part.region;
  as_read.label = m.face_labels.empty() ? part.label : m.face_labels[0];
  as_read.mesh = m;
  VerifyOptions vo;
  vo.self_intersections = false;  // verify.h tested the parts in memory; rounding cannot add one
                                  // without also producing a defect counted here
  const PartCheck pc = check_part(as_read, vo);
  out.boundary_edges = pc.boundary_edges;
  out.nonmanifold_edges = pc.nonmanifold_edges;
  out.nonmanifold_vertices = pc.nonmanifold_vertices;
  out.misoriented_edges = pc.misoriented_edges;
  out.volume_mm3 = pc.volume_mm3;

  const std::string degenerate =
      std::to_string(out.repeated_vertex_faces + out.zero_area_faces) + " degenerate faces (" +
      std::to_string(out.repeated_vertex_faces) + " with corners fallen together, " +
      std::to_string(out.zero_area_faces) + " of zero area), first face " +
      std::to_string(first_degenerate);
  if (out.faces != out.expected_faces || out.vertices != out.expected_vertices) {
    out.message = file + ": has " + std::to_string(out.faces) + " faces and " +
                  std::to_string(out.vertices) + " vertices as read back, the part has " +
                  std::to_string(out.expected_faces) + " and " +
                  std::to_string(out.expected_vertices);
    if (first_degenerate != static_cast<size_t>(-1)) out.message += "; " + degenerate;
  } else if (first_degenerate != static_cast<size_t>(-1)) {
    out.message = file + ": " + degenerate;
  } else if (!pc.ok()) {
    out.message = file + ": " + pc.message;
  }
  return out;
}

DeliveryCheck check_delivered_files(const std::vector<std::filesystem::path>& files,
                                    const std::vector<Part>& parts, double input_volume_mm3,
                                    const DeliveryOptions& options) {
  std::vector<std::string> names;
  for (const auto& f : files) names.push_back(f.filename().string());
  return check_all(files.size(), names, parts, input_volume_mm3, options,
                   [&](size_t i) { return read_mesh(files[i]); });
}

DeliveryCheck check_delivered_bytes(const std::vector<std::string_view>& bytes,
                                    const std::vector<std::string>& names, MeshFormat format,
                                    const std::vector<Part>& parts, double input_volume_mm3,
                                    const DeliveryOptions& options) {
  return check_all(bytes.size(), names, parts, input_volume_mm3, options,
                   [&](size_t i) { return read_mesh_from_memory(bytes[i], format); });
}

}  // namespace volseg
