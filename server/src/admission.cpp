#include "admission.h"

#include <cmath>
#include <exception>
#include <new>

#include "volseg/io.h"
#include "volseg/validate.h"

namespace volseg::server {

namespace {

Expected<AdmittedInput> admit(std::string_view bytes, MeshFormat format, const SegmentOptions& options,
                              const AdmissionLimits& limits, Context& ctx) {
  // Checks the requested resolution, not TetGen's output: the -q bound's Steiner points come on
  // top, more the tighter discretize.radius_edge_ratio (sphere-cap at 20k: 14.5k tets at 1.6,
  // 22.6k at 1.1). Not estimated here; the discretize timeout bounds the run.
  if (options.discretize.target_tets > limits.max_tets)
    return service_error(Error{ErrorCode::kInvalidOption,
                               "target_tets " + std::to_string(options.discretize.target_tets) +
                                   " is over this server's limit of " +
                                   std::to_string(limits.max_tets) + " (--max-tets)"});
  ReadOptions ro;
  ro.format = format;
  ro.max_faces = limits.max_faces;
  ro.max_vertices = 3 * limits.max_faces;  // a triangle soup has three points per face
  ro.max_bytes = limits.max_upload_bytes;
  auto mesh = read_mesh_from_memory(bytes, format, ro);
  if (!mesh) return service_error(mesh.error());

  AttributedMesh copy = mesh.value();
  ValidateOptions vo = options.validate;
  vo.check_self_intersections = false;  // the worker runs it
  ValidationResult v = validate(std::move(copy), vo, ctx);
  if (Status c = ctx.check(); !c.ok()) return service_error(ServiceCode::kClientGone, c.error().message);
  if (!v.report.ok()) return service_error(v.report.first_error());

  if (options.discretize.max_edge_mm > 0) {
    // A regular tet of edge a has volume a³/(6√2).
    const double a = options.discretize.max_edge_mm;
    const double estimate = v.report.volume_mm3 / (a * a * a / (6 * std::sqrt(2.0)));
    if (estimate > static_cast<double>(limits.max_tets))
      return service_error(Error{
          ErrorCode::kInvalidOption,
          "max_edge_mm " + std::to_string(a) + " on a solid of " +
              std::to_string(v.report.volume_mm3) + " mm^3 means about " +
              std::to_string(static_cast<uint64_t>(estimate)) + " tets, over this server's limit of " +
              std::to_string(limits.max_tets) + " (--max-tets)"});
  }
  AdmittedInput out;
  out.faces = mesh->mesh.num_faces();
  out.mesh = std::make_shared<const AttributedMesh>(std::move(mesh.value()));
  return out;
}

}  // namespace

Expected<AdmittedInput> admit_upload(std::string_view bytes, MeshFormat format,
                                     const SegmentOptions& options, const AdmissionLimits& limits,
                                     Context& ctx) {
  // Runs on the intake threads for a request that waits for the answer: nothing may escape.
  try {
    return admit(bytes, format, options, limits, ctx);
  } catch (const std::bad_alloc&) {
    return service_error(Error{ErrorCode::kTooLarge, "out of memory while decoding and checking the upload"});
  } catch (const std::exception& e) {
    return service_error(Error{ErrorCode::kInternal, std::string("unexpected exception in admission: ") + e.what()});
  } catch (...) {
    return service_error(Error{ErrorCode::kInternal, "unexpected exception in admission"});
  }
}

}  // namespace volseg::server
