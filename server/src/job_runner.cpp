#include "job_runner.h"

#include <chrono>

#include "part_checksum.h"
#include "volseg/delivery.h"
#include "volseg/export.h"

namespace volseg::server {

JobOutcome run_segmentation_job(const JobSpec& spec, Context& ctx) {
  JobOutcome out;
  if (!spec.input) {
    out.error = make_error(ErrorCode::kInternal, "the job has no input mesh");
    return out;
  }
  // segment() takes its input by value; the store keeps the original until the job ends.
  auto seg = segment(*spec.input, spec.options, ctx);
  if (!seg) {
    out.error = seg.error();
    return out;
  }
  const auto encode_start = std::chrono::steady_clock::now();
  auto result = std::make_shared<JobResult>();
  WriteOptions wo;
  wo.draco_position_bits = -1;  // lossless for float32 coordinates
  std::vector<std::string> names;
  const size_t n = seg->parts.parts.size();
  for (size_t i = 0; i < n; ++i) {
    if (Status c = ctx.check(); !c.ok()) {
      out.error = c.error();
      return out;
    }
    ctx.progress("encode", static_cast<double>(i) / static_cast<double>(n));
    AttributedMesh m = part_mesh(seg.value(), i);
    auto bytes = write_mesh_to_memory(m, MeshFormat::kDraco, wo);
    if (!bytes) {
      out.error = bytes.error();
      return out;
    }
    const Part& p = seg->parts.parts[i];
    PartData d;
    d.index = static_cast<uint32_t>(i);
    d.label = p.label;
    const PaletteEntry* e = seg->input.palette.find(p.label);
    d.label_name = e ? e->name : "label " + std::to_string(p.label);
    d.color = to_hex(e ? e->color : default_color(p.label));
    d.file_name = part_file_name(seg.value(), i, spec.part_format);
    d.vertices = p.mesh.num_vertices();
    d.faces = p.mesh.num_faces();
    d.volume_mm3 = p.volume_mm3;
    d.draco = std::move(bytes.value());
    d.sha256 = proto::sha256(d.draco);
    names.push_back(d.file_name);
    result->parts.push_back(std::move(d));
  }
  // What the client receives, decoded as it will be (delivery.h): a part a
  // slicer would reject or repair fails the job, as it makes `volseg segment`
  // exit 1, with the message naming the part and its first defect.
  std::vector<std::string_view> delivered_bytes;
  for (const PartData& d : result->parts) delivered_bytes.emplace_back(d.draco);
  const DeliveryCheck delivered = check_delivered_bytes(delivered_bytes, names, MeshFormat::kDraco, seg.value());
  if (!delivered.ok()) {
    out.error = make_error(ErrorCode::kInternal,
                           "a delivered part is not clean (float32 Draco as sent): " + delivered.message);
    return out;
  }
  ctx.progress("encode", 1);
  const double encode_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - encode_start).count();
  // The same report `volseg segment` writes; "export" is the encoding time here.
  result->report_json =
      report_json(seg.value(), spec.options, spec.input_name, names, encode_s, &delivered);
  result->tets = seg->tets;
  result->verified = !spec.options.verify || seg->check.ok();
  result->verify_message = seg->check.message;
  result->warnings = seg->warnings;
  result->pipeline_seconds = seg->total_seconds;
  out.result = std::move(result);
  return out;
}

}  // namespace volseg::server
