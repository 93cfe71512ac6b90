// grpc.health.v1.Health/Check through a generic stub, for the server suites
// (server_test in process, service_e2e_test against a child): no generated
// health stubs needed.
#pragma once

#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>

#include <future>
#include <memory>
#include <string>
#include <vector>

namespace volseg::test {

// The reply's status (1 SERVING, 2 NOT_SERVING, 0 UNKNOWN: the default value
// is not sent), minus the gRPC code when the call fails, -100 on a reply that
// does not parse. `service` empty: the whole server.
inline int health_status(const std::shared_ptr<grpc::Channel>& channel,
                         const std::string& service = "") {
  grpc::GenericStub stub(channel);
  std::string req;  // HealthCheckRequest: field 1, length-delimited
  if (!service.empty()) {
    req.push_back(0x0a);
    req.push_back(static_cast<char>(service.size()));
    req += service;
  }
  grpc::Slice slice(req);
  grpc::ByteBuffer request(&slice, 1), response;
  grpc::ClientContext ctx;
  std::promise<grpc::Status> done;
  stub.UnaryCall(&ctx, "/grpc.health.v1.Health/Check", grpc::StubOptions(), &request, &response,
                 [&](grpc::Status s) { done.set_value(s); });
  grpc::Status s = done.get_future().get();
  if (!s.ok()) return -static_cast<int>(s.error_code());
  std::vector<grpc::Slice> slices;
  (void)response.Dump(&slices);
  std::string bytes;
  for (const auto& sl : slices) bytes.append(reinterpret_cast<const char*>(sl.begin()), sl.size());
  if (bytes.empty()) return 0;
  return bytes.size() == 2 && bytes[0] == 0x08 ? bytes[1] : -100;  // field 1: the status
}

inline int health_status(const std::string& address) {
  return health_status(grpc::CreateChannel(address, grpc::InsecureChannelCredentials()));
}

}  // namespace volseg::test
