// Byte encodings of what the Redis store keeps as blobs: a decoded upload
// (AttributedMesh, exact doubles) and a job's result (report, parts with their
// Draco bytes and digests). Little endian, length-prefixed, versioned; decode
// answers kInternal naming the field when the bytes are cut or foreign.
#pragma once

#include <string>
#include <string_view>

#include "errors.h"
#include "job.h"

namespace volseg::server {

std::string encode_mesh(const AttributedMesh& mesh);
Expected<AttributedMesh> decode_mesh(std::string_view bytes);

std::string encode_result(const JobResult& result);
Expected<JobResult> decode_result(std::string_view bytes);

}  // namespace volseg::server
