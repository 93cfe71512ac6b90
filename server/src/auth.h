// Bearer-token check for every volseg.v1 call (--auth-token-file). Health
// and reflection are not checked: probes must work without the secret.
#pragma once

#include <optional>
#include <string>

#include "errors.h"

namespace grpc {
class CallbackServerContext;
}

namespace volseg::server {

class AuthCheck {
 public:
  explicit AuthCheck(std::string token = {}) : token_(std::move(token)) {}
  bool enabled() const { return !token_.empty(); }
  // nullopt when the call may proceed, else kUnauthenticated.
  std::optional<ServiceError> check(const grpc::CallbackServerContext& ctx) const;
  // The same check on an HTTP Authorization header (nullptr: absent); the REST face.
  std::optional<ServiceError> check_header(const std::string* authorization) const;

 private:
  std::string token_;
};

// The token from a file: its content without surrounding whitespace.
// kIoError when unreadable, kInvalidOption when empty or containing whitespace.
Result<std::string> read_token_file(const std::string& path);

}  // namespace volseg::server
