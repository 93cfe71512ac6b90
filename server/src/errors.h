// Service errors: the core's ErrorCode plus the conditions only the service
// knows (unknown job, full queue, ...). error_mapping() is the one table that
// gives each of them its gRPC status and its HTTP status and problem title;
// to_grpc_status() and the REST face's problem+json both read it.
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <variant>

#include "volseg/result.h"

namespace grpc {
class Status;
}

namespace volseg::server {

enum class ServiceCode {
  kBadRequest,        // malformed request: no header, empty chunk, bad field
  kUploadTooLarge,    // over --max-upload-mb (or a chunk over 1 MiB)
  kNotFound,          // no such job
  kEvicted,           // the job existed but the retention policy removed it
  kAlreadyExists,     // idempotency key reused with different options
  kNotReady,          // the job is not in the state the call needs (FetchParts before SUCCEEDED)
  kQueueFull,         // --queue-size jobs are already waiting
  kStreamLimit,       // --max-streams streaming calls are already open
  kUnauthenticated,   // missing or wrong bearer token
  kShuttingDown,      // the server no longer accepts jobs
  kClientGone,        // the caller cancelled or its deadline passed
  kUnsupportedMedia,  // REST: a Content-Type or input_format the server does not read
  kNoRoute,           // REST: no such path
  kMethodNotAllowed,  // REST: the path exists, not with this method
  kNoSuchPart,        // REST: a part index the job does not have
  kRangeNotSatisfiable,  // REST: a Range outside the part's bytes
  kStoreUnavailable,  // the job store (Redis) cannot be reached; retry later
};

const char* service_code_name(ServiceCode code);

struct ServiceError {
  std::variant<ErrorCode, ServiceCode> code = ErrorCode::kInternal;
  std::string message;

  // The code's stable name: "OPEN_BOUNDARY", "QUEUE_FULL", ...
  std::string code_name() const;
};

inline ServiceError service_error(ServiceCode code, std::string message) {
  return {code, std::move(message)};
}
inline ServiceError service_error(const Error& core) { return {core.code, core.message}; }

// One row of THE mapping (docs/service.md, "Errors", has the table).
struct ErrorMapping {
  int grpc_code = 13;        // grpc::StatusCode numbering (google.rpc.Code)
  int http_status = 500;     // the REST face's status
  const char* title = "";    // problem+json "title": fixed per row
};
ErrorMapping error_mapping(const ServiceError& error);

grpc::Status to_grpc_status(const ServiceError& error);
// The numeric gRPC code of to_grpc_status (for JobError.grpc_code).
int grpc_code_number(const ServiceError& error);

// A value or a ServiceError: the core's Result with the service's error type.
template <class T>
using Expected = volseg::Result<T, ServiceError>;

}  // namespace volseg::server
