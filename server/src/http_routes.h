// The REST face's route table: the one list the HTTP server registers and
// tests/rest_e2e_test.cpp compares with docs/openapi.yaml, so the document
// and the server cannot drift apart. Plain data, no httplib.
#pragma once

#include <array>
#include <string_view>

namespace volseg::server {

enum class HttpRoute {
  kSubmit, kList, kGet, kCancel, kEvents, kReport, kPart,
  kHealthLive, kHealthReady, kMetrics,
};

struct HttpRouteInfo {
  HttpRoute route;
  std::string_view method;   // "GET", "POST"
  std::string_view path;     // as in docs/openapi.yaml, {param} for path parameters
  std::string_view pattern;  // the regex httplib matches (one capture per parameter)
  bool authenticated;        // needs the bearer token when --auth-token-file is set
};

inline constexpr std::array<HttpRouteInfo, 10> kHttpRoutes = {{
    {HttpRoute::kSubmit, "POST", "/v1/jobs", R"(/v1/jobs)", true},
    {HttpRoute::kList, "GET", "/v1/jobs", R"(/v1/jobs)", true},
    {HttpRoute::kGet, "GET", "/v1/jobs/{id}", R"(/v1/jobs/([^/:]+))", true},
    {HttpRoute::kCancel, "POST", "/v1/jobs/{id}:cancel", R"(/v1/jobs/([^/:]+):cancel)", true},
    {HttpRoute::kEvents, "GET", "/v1/jobs/{id}/events", R"(/v1/jobs/([^/:]+)/events)", true},
    {HttpRoute::kReport, "GET", "/v1/jobs/{id}/report", R"(/v1/jobs/([^/:]+)/report)", true},
    {HttpRoute::kPart, "GET", "/v1/jobs/{id}/parts/{n}", R"(/v1/jobs/([^/:]+)/parts/([^/:]+))", true},
    // Probes and scrapes stay open, as gRPC health does.
    {HttpRoute::kHealthLive, "GET", "/healthz", R"(/healthz)", false},
    {HttpRoute::kHealthReady, "GET", "/readyz", R"(/readyz)", false},
    {HttpRoute::kMetrics, "GET", "/metrics", R"(/metrics)", false},
}};

}  // namespace volseg::server
