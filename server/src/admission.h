// Admission of an upload: decode the Draco (or PLY) bytes under the server's limits
// and run the cheap input checks, so that a corrupt or invalid mesh is
// refused before it becomes a job. The worker's segment() repeats the full
// validation (with the self-intersection test, O(F log F)).
#pragma once

#include <memory>
#include <string_view>

#include "errors.h"
#include "volseg/context.h"
#include "volseg/io.h"
#include "volseg/mesh.h"
#include "volseg/pipeline.h"

namespace volseg::server {

struct AdmissionLimits {
  uint64_t max_upload_bytes = uint64_t{256} << 20;  // --max-upload-mb
  uint64_t max_faces = 5'000'000;                   // --max-faces
  uint64_t max_tets = 5'000'000;                    // --max-tets: target_tets, or the estimate from max_edge_mm
};

struct AdmittedInput {
  std::shared_ptr<const AttributedMesh> mesh;  // as decoded (not oriented): segment() gets what local read_mesh gives
  uint64_t faces = 0;
};

// format: MeshFormat::kDraco or kPly (JobHeader.input_format).
Expected<AdmittedInput> admit_upload(std::string_view bytes, MeshFormat format,
                                     const SegmentOptions& options, const AdmissionLimits& limits,
                                     Context& ctx);

}  // namespace volseg::server
