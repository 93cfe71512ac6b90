// The gRPC SubmitJob path after the stream (server/src/service.cpp): the bytes
// are a sequence of SubmitJobRequest messages, each a varint length and the
// message (as protobuf's delimited format). The first must carry the
// JobHeader; its options go through to_core, the chunks' bytes, in order,
// through admit_upload with the header's input_format (Draco or PLY), under
// small limits. Every refusal must be the client's fault (a 4xx), with a message.
#include <google/protobuf/io/coded_stream.h>

#include "admission.h"
#include "convert.h"
#include "harness.h"
#include "support.h"

namespace {

using namespace volseg;
using namespace volseg::server;

void check_refusal(const ServiceError& e, const char* where) {
  if (e.message.empty()) fuzz::fuzz_fail(std::string(where) + ": a refusal without a message");
  const int status = error_mapping(e).http_status;
  if (status < 400 || status >= 500)
    fuzz::fuzz_fail(std::string(where) + ": a bad upload answered " + std::to_string(status) + " " +
                    e.code_name() + ": " + e.message);
}

// The messages of the stream; false when the framing is broken.
bool parse_stream(const uint8_t* data, size_t size, std::vector<v1::SubmitJobRequest>& out) {
  google::protobuf::io::CodedInputStream in(data, static_cast<int>(size));
  while (in.BytesUntilLimit() != 0 && out.size() < 64) {
    uint32_t length = 0;
    if (!in.ReadVarint32(&length)) return false;
    const auto limit = in.PushLimit(static_cast<int>(length));
    v1::SubmitJobRequest m;
    if (!m.ParseFromCodedStream(&in) || !in.ConsumedEntireMessage()) return false;
    in.PopLimit(limit);
    out.push_back(std::move(m));
  }
  return true;
}

}  // namespace

VOLSEG_FUZZ_TARGET(submit_upload) {
  if (size > (1u << 20)) return 0;
  std::vector<v1::SubmitJobRequest> stream;
  if (!parse_stream(data, size, stream) || stream.empty() || !stream[0].has_header()) return 0;
  const v1::JobHeader& header = stream[0].header();
  auto core = to_core(header.options());
  if (!core) {
    check_refusal(core.error(), "to_core");
    return 0;
  }
  std::string bytes;
  for (size_t i = 1; i < stream.size(); ++i) {
    if (stream[i].payload_case() != v1::SubmitJobRequest::kChunk) return 0;
    bytes += stream[i].chunk();
  }
  AdmissionLimits limits;
  limits.max_upload_bytes = 1u << 20;
  limits.max_faces = 100'000;
  limits.max_tets = 100'000;
  const MeshFormat format =
      header.input_format() == v1::INPUT_FORMAT_PLY ? MeshFormat::kPly : MeshFormat::kDraco;
  Context ctx;
  auto admitted = admit_upload(bytes, format, core->options, limits, ctx);
  if (!admitted) {
    check_refusal(admitted.error(), "admit_upload");
    return 0;
  }
  if (!admitted->mesh) fuzz::fuzz_fail("admitted without a mesh");
  fuzz::check_mesh(*admitted->mesh, "admit_upload");
  if (admitted->faces != admitted->mesh->mesh.num_faces()) fuzz::fuzz_fail("admitted face count differs");
  return 0;
}
