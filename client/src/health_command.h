// `volseg health`: one grpc.health.v1.Health/Check call to a volseg-server,
// exit 0 only when the answer is SERVING. The container image's HEALTHCHECK
// and scripts use it (docs/deployment.md); Kubernetes uses its native gRPC probe.
#pragma once

#include <memory>
#include <optional>
#include <string>

namespace CLI {
class App;
}

namespace volseg::client {

struct ConnectOptions;

// grpc.health.v1.HealthCheckResponse.ServingStatus values.
enum class ServingStatus { kUnknown = 0, kServing = 1, kNotServing = 2, kServiceUnknown = 3 };
const char* serving_status_name(ServingStatus s);

struct HealthReply {
  bool reached = false;          // the call returned OK and the reply parsed
  int grpc_code = 0;             // grpc::StatusCode of the call
  std::string message;           // "UNAVAILABLE: ..." when !reached
  ServingStatus status = ServingStatus::kUnknown;
};

// Health/Check for `service` ("" is the whole server), failing after timeout_s.
// Needs no token: the server lets health probes through without one.
HealthReply check_health(const ConnectOptions& options, const std::string& service, double timeout_s);

}  // namespace volseg::client

namespace volseg::cli {

class HealthCommand {
 public:
  HealthCommand();
  ~HealthCommand();
  // Registers `health` on the `volseg` app.
  void add_to(CLI::App& app);
  // After parsing: the exit code when `health` was chosen, else nullopt.
  std::optional<int> run();

 private:
  struct Args;
  std::unique_ptr<Args> args_;
};

}  // namespace volseg::cli
