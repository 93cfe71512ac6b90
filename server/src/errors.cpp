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
  }
  return "UNKNOWN";
}

std::string ServiceError::code_name() const {
  if (const auto* c = std::get_if<ErrorCode>(&code)) return error_code_name(*c);
  return service_code_name(std::get<ServiceCode>(code));
}

namespace {

grpc::StatusCode map_core(ErrorCode code) {
  switch (code) {
    case ErrorCode::kOk: return grpc::StatusCode::OK;
    case ErrorCode::kCancelled: return grpc::StatusCode::CANCELLED;
    case ErrorCode::kDeadlineExceeded: return grpc::StatusCode::DEADLINE_EXCEEDED;
    // The input is valid but the method could not process it with these
    // options: retrying unchanged will not help, other options may.
    case ErrorCode::kTetrahedralizationFailed:
    case ErrorCode::kPartitionFailed: return grpc::StatusCode::FAILED_PRECONDITION;
    case ErrorCode::kInternal: return grpc::StatusCode::INTERNAL;
    default: break;
  }
  // Every other code is the caller's: the mesh or an option (result.h).
  return is_input_error(code) ? grpc::StatusCode::INVALID_ARGUMENT : grpc::StatusCode::INTERNAL;
}

grpc::StatusCode map_service(ServiceCode code) {
  switch (code) {
    case ServiceCode::kBadRequest:
    case ServiceCode::kUploadTooLarge: return grpc::StatusCode::INVALID_ARGUMENT;
    case ServiceCode::kNotFound:
    case ServiceCode::kEvicted: return grpc::StatusCode::NOT_FOUND;
    case ServiceCode::kAlreadyExists: return grpc::StatusCode::ALREADY_EXISTS;
    case ServiceCode::kNotReady: return grpc::StatusCode::FAILED_PRECONDITION;
    case ServiceCode::kQueueFull:
    case ServiceCode::kStreamLimit: return grpc::StatusCode::RESOURCE_EXHAUSTED;
    case ServiceCode::kUnauthenticated: return grpc::StatusCode::UNAUTHENTICATED;
    case ServiceCode::kShuttingDown: return grpc::StatusCode::UNAVAILABLE;
    case ServiceCode::kClientGone: return grpc::StatusCode::CANCELLED;
  }
  return grpc::StatusCode::INTERNAL;
}

}  // namespace

grpc::Status to_grpc_status(const ServiceError& error) {
  const grpc::StatusCode code = std::visit(
      [](auto c) {
        if constexpr (std::is_same_v<decltype(c), ErrorCode>) return map_core(c);
        else return map_service(c);
      },
      error.code);
  if (code == grpc::StatusCode::OK) return grpc::Status::OK;
  // The message leads with the code name so that logs and clients can match on it.
  return {code, error.code_name() + ": " + error.message};
}

int grpc_code_number(const ServiceError& error) {
  return static_cast<int>(to_grpc_status(error).error_code());
}

}  // namespace volseg::server
