#include "errors.h"

#include <grpcpp/support/status.h>

namespace volseg::server {

const char* service_code_name(ServiceCode code) {
  switch (code) {
    case ServiceCode::kBadRequest: return "BAD_REQUEST";
    case ServiceCode::kUploadTooLarge: return "UPLOAD_TOO_LARGE";
    case ServiceCode::kNotFound: return "JOB_NOT_FOUND";
    case ServiceCode::kEvicted: return "JOB_EVICTED";
    case ServiceCode::kAlreadyExists: return "IDEMPOTENCY_KEY_REUSED";
    case ServiceCode::kNotReady: return "JOB_NOT_READY";
    case ServiceCode::kQueueFull: return "QUEUE_FULL";
    case ServiceCode::kStreamLimit: return "TOO_MANY_STREAMS";
    case ServiceCode::kUnauthenticated: return "UNAUTHENTICATED";
    case ServiceCode::kShuttingDown: return "SHUTTING_DOWN";
    case ServiceCode::kClientGone: return "CLIENT_GONE";
    case ServiceCode::kUnsupportedMedia: return "UNSUPPORTED_MEDIA_TYPE";
    case ServiceCode::kNoRoute: return "NO_SUCH_ROUTE";
    case ServiceCode::kMethodNotAllowed: return "METHOD_NOT_ALLOWED";
    case ServiceCode::kNoSuchPart: return "PART_NOT_FOUND";
    case ServiceCode::kRangeNotSatisfiable: return "RANGE_NOT_SATISFIABLE";
    case ServiceCode::kStoreUnavailable: return "STORE_UNAVAILABLE";
  }
  return "UNKNOWN";
}

std::string ServiceError::code_name() const {
  if (const auto* c = std::get_if<ErrorCode>(&code)) return error_code_name(*c);
  return service_code_name(std::get<ServiceCode>(code));
}

namespace {

using S = grpc::StatusCode;

ErrorMapping row(S grpc, int http, const char* title) { return {static_cast<int>(grpc), http, title}; }

ErrorMapping map_core(ErrorCode code) {
  switch (code) {
    case ErrorCode::kOk: return row(S::OK, 200, "OK");
    case ErrorCode::kCancelled: return row(S::CANCELLED, 409, "The job was cancelled");
    case ErrorCode::kDeadlineExceeded: return row(S::DEADLINE_EXCEEDED, 504, "Deadline exceeded");
    // The input is valid but the method could not process it with these
    // options: retrying unchanged will not help, other options may.
    case ErrorCode::kTetrahedralizationFailed:
    case ErrorCode::kPartitionFailed: return row(S::FAILED_PRECONDITION, 422, "The mesh could not be segmented with these options");
    case ErrorCode::kInternal: return row(S::INTERNAL, 500, "Internal error");
    // Over --max-faces: the request is too large to be processed at all.
    case ErrorCode::kTooLarge: return row(S::INVALID_ARGUMENT, 413, "The mesh is over this server's size limit");
    case ErrorCode::kUnknownFormat: return row(S::INVALID_ARGUMENT, 415, "The upload is not a mesh format the server reads");
    case ErrorCode::kInvalidOption: return row(S::INVALID_ARGUMENT, 400, "An option is out of range");
    case ErrorCode::kParseError: return row(S::INVALID_ARGUMENT, 400, "The upload could not be decoded");
    default: break;
  }
  // Every other code is the caller's: the mesh or an option (result.h).
  return is_input_error(code) ? row(S::INVALID_ARGUMENT, 400, "The mesh is not a valid input")
                              : row(S::INTERNAL, 500, "Internal error");
}

ErrorMapping map_service(ServiceCode code) {
  switch (code) {
    case ServiceCode::kBadRequest: return row(S::INVALID_ARGUMENT, 400, "Bad request");
    // Not RESOURCE_EXHAUSTED: retrying an oversized request unchanged cannot succeed.
    case ServiceCode::kUploadTooLarge: return row(S::INVALID_ARGUMENT, 413, "The upload is over this server's size limit");
    case ServiceCode::kNotFound: return row(S::NOT_FOUND, 404, "No such job");
    case ServiceCode::kEvicted: return row(S::NOT_FOUND, 410, "The job was evicted");
    case ServiceCode::kAlreadyExists: return row(S::ALREADY_EXISTS, 409, "The idempotency key was used with other options");
    case ServiceCode::kNotReady: return row(S::FAILED_PRECONDITION, 409, "The job is not in the state this call needs");
    // The two conditions a retry later can clear.
    case ServiceCode::kQueueFull: return row(S::RESOURCE_EXHAUSTED, 503, "The job queue is full");
    case ServiceCode::kStreamLimit: return row(S::RESOURCE_EXHAUSTED, 503, "Too many open streams");
    case ServiceCode::kUnauthenticated: return row(S::UNAUTHENTICATED, 401, "Authentication required");
    case ServiceCode::kShuttingDown: return row(S::UNAVAILABLE, 503, "The server is shutting down");
    // 499 (nginx's "client closed request"): never seen by the client, only in logs and metrics.
    case ServiceCode::kClientGone: return row(S::CANCELLED, 499, "The client went away");
    case ServiceCode::kUnsupportedMedia: return row(S::INVALID_ARGUMENT, 415, "Unsupported media type");
    case ServiceCode::kNoRoute: return row(S::UNIMPLEMENTED, 404, "No such route");
    case ServiceCode::kMethodNotAllowed: return row(S::UNIMPLEMENTED, 405, "Method not allowed");
    case ServiceCode::kNoSuchPart: return row(S::NOT_FOUND, 404, "No such part");
    case ServiceCode::kRangeNotSatisfiable: return row(S::OUT_OF_RANGE, 416, "Range not satisfiable");
    case ServiceCode::kStoreUnavailable: return row(S::UNAVAILABLE, 503, "The job store is unavailable");
  }
  return row(S::INTERNAL, 500, "Internal error");
}

}  // namespace

ErrorMapping error_mapping(const ServiceError& error) {
  return std::visit(
      [](auto c) {
        if constexpr (std::is_same_v<decltype(c), ErrorCode>) return map_core(c);
        else return map_service(c);
      },
      error.code);
}

grpc::Status to_grpc_status(const ServiceError& error) {
  const auto code = static_cast<grpc::StatusCode>(error_mapping(error).grpc_code);
  if (code == grpc::StatusCode::OK) return grpc::Status::OK;
  // The message leads with the code name so that logs and clients can match on it.
  return {code, error.code_name() + ": " + error.message};
}

int grpc_code_number(const ServiceError& error) { return error_mapping(error).grpc_code; }

}  // namespace volseg::server
