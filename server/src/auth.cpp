#include "auth.h"

#include <grpcpp/server_context.h>

#include <algorithm>

#include "volseg/io.h"

namespace volseg::server {
namespace {

// Comparison time does not depend on where the strings differ.
bool constant_time_equal(std::string_view a, std::string_view b) {
  unsigned char diff = a.size() == b.size() ? 0 : 1;
  const size_t n = std::max(a.size(), b.size());
  for (size_t i = 0; i < n; ++i) {
    const char x = i < a.size() ? a[i] : 0, y = i < b.size() ? b[i] : 0;
    diff |= static_cast<unsigned char>(x ^ y);
  }
  return diff == 0;
}

}  // namespace

std::optional<ServiceError> AuthCheck::check(const grpc::CallbackServerContext& ctx) const {
  if (!enabled()) return std::nullopt;
  const auto& md = ctx.client_metadata();
  auto it = md.find("authorization");
  if (it == md.end())
    return service_error(ServiceCode::kUnauthenticated,
                         "this server requires the metadata 'authorization: Bearer <token>'");
  const std::string value(it->second.data(), it->second.size());
  return check_header(&value);
}

std::optional<ServiceError> AuthCheck::check_header(const std::string* authorization) const {
  if (!enabled()) return std::nullopt;
  if (!authorization)
    return service_error(ServiceCode::kUnauthenticated,
                         "this server requires the header 'Authorization: Bearer <token>'");
  std::string_view value(*authorization);
  constexpr std::string_view kBearer = "Bearer ";
  if (value.substr(0, kBearer.size()) != kBearer ||
      !constant_time_equal(value.substr(kBearer.size()), token_))
    return service_error(ServiceCode::kUnauthenticated, "the bearer token is not valid");
  return std::nullopt;
}

Result<std::string> read_token_file(const std::string& path) {
  auto bytes = read_file_bytes(path);
  if (!bytes) return make_error(ErrorCode::kIoError, "the token file: " + bytes.error().message);
  std::string t = std::move(*bytes);
  const auto first = t.find_first_not_of(" \t\r\n");
  const auto last = t.find_last_not_of(" \t\r\n");
  t = first == std::string::npos ? "" : t.substr(first, last - first + 1);
  if (t.empty()) return make_error(ErrorCode::kInvalidOption, "the token file " + path + " is empty");
  if (t.find_first_of(" \t\r\n") != std::string::npos)
    return make_error(ErrorCode::kInvalidOption, "the token in " + path + " contains whitespace");
  return t;
}

}  // namespace volseg::server
