// Checking what is delivered, not what is in memory: every part file is read
// back exactly as written (STL float32, 3MF, Draco, OBJ, PLY) with volseg's own
// readers and checked as a slicer would load it: closed, manifold, consistently
// and outward oriented, no degenerate face (a repeated vertex after the
// reader's welding, or zero area at the file's precision), the same faces and
// vertices as the part in memory (a writer or a format must not drop or merge
// any), and the delivered volumes adding up to the input's.
//
// `volseg segment` exits 1 when a part fails, the message naming the file and
// its first defect; the service fails the job with that message and records
// the check in the report (docs/report.md "delivery", docs/method.md "Verification").
#pragma once

#include <cstddef>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "volseg/io.h"
#include "volseg/mesh.h"
#include "volseg/parts.h"

namespace volseg {

struct DeliveryOptions {
  double volume_rel_tol = 1e-5;  // allowed |Σ delivered volumes − input volume| / input volume
  // Figures only (never a failure): the feature sizes issue 21 sets as goals.
  double short_edge_mm = 1e-3;      // edges shorter than this are counted (1 µm)
  double small_angle_deg = 1.0;     // faces with a corner angle below this are counted
  // The validated input the parts were made from (Segmentation::input.mesh),
  // or null: when given, the small-angle faces that are input triangles kept
  // whole are counted apart (DeliveredPart::input_small_angle_faces). The
  // outer surface must stay the input's, so those needles are the model's own.
  const TriMesh* input = nullptr;
};

// One delivered part file as read back.
struct DeliveredPart {
  std::string file;                // the part's file name
  size_t faces = 0, vertices = 0;  // as read back
  size_t expected_faces = 0, expected_vertices = 0;  // the part in memory
  size_t repeated_vertex_faces = 0;  // faces naming one vertex twice (corners fell together)
  size_t zero_area_faces = 0;        // collinear corners at the file's precision
  size_t boundary_edges = 0, nonmanifold_edges = 0, nonmanifold_vertices = 0,
         misoriented_edges = 0;
  double volume_mm3 = 0;  // signed volume of the delivered surface
  size_t short_edges = 0;        // face edges (each face's three) below short_edge_mm
  size_t small_angle_faces = 0;  // faces with a corner angle below small_angle_deg
  size_t input_small_angle_faces = 0;  // ... of those, input triangles kept whole (the part in
                                       // memory; 0 without DeliveryOptions::input)
  double min_edge_mm = 0, min_angle_deg = 0;  // over the faces (0 with none)
  std::string message;    // the first defect, naming the file; empty when clean
  bool ok() const { return message.empty(); }
};

struct DeliveryCheck {
  std::vector<DeliveredPart> parts;
  size_t failed_parts = 0;
  double volume_sum_mm3 = 0;    // Σ delivered volumes
  double input_volume_mm3 = 0;  // the validated input's
  double relative_volume_error = 0;
  std::string message;  // the first defect (a part's, else the volume sum's); empty when ok
  bool ok() const { return message.empty(); }
};

// One part's delivered mesh (already read back) against the part in memory.
DeliveredPart check_delivered_mesh(const AttributedMesh& delivered, const Part& part,
                                   const std::string& file, const DeliveryOptions& options = {});

// Reads each file back (format from its extension) and checks it; parts[i] is
// the part written to files[i]. A file that cannot be read is a defect.
DeliveryCheck check_delivered_files(const std::vector<std::filesystem::path>& files,
                                    const std::vector<Part>& parts, double input_volume_mm3,
                                    const DeliveryOptions& options = {});

// The same for parts delivered as bytes in `format` (the service's Draco).
DeliveryCheck check_delivered_bytes(const std::vector<std::string_view>& bytes,
                                    const std::vector<std::string>& names, MeshFormat format,
                                    const std::vector<Part>& parts, double input_volume_mm3,
                                    const DeliveryOptions& options = {});

}  // namespace volseg
