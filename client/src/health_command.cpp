#include "health_command.h"

#include <CLI/CLI.hpp>
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>

#include <chrono>
#include <cstdio>
#include <future>

#include "service_client.h"
#include "volseg/io.h"

namespace volseg::client {
namespace {

// grpc.health.v1 has two one-field messages, so they are encoded here by hand
// (protobuf wire format) instead of generating code for a proto we do not own.
void put_varint(std::string& out, uint64_t v) {
  while (v >= 0x80) {
    out.push_back(static_cast<char>((v & 0x7f) | 0x80));
    v >>= 7;
  }
  out.push_back(static_cast<char>(v));
}

bool get_varint(const std::string& in, size_t& pos, uint64_t& v) {
  v = 0;
  for (int shift = 0; shift < 64 && pos < in.size(); shift += 7) {
    const auto byte = static_cast<uint8_t>(in[pos++]);
    v |= uint64_t{byte & 0x7fu} << shift;
    if (!(byte & 0x80)) return true;
  }
  return false;
}

// HealthCheckRequest { string service = 1; }
std::string encode_request(const std::string& service) {
  std::string out;
  if (service.empty()) return out;  // proto3 leaves the default value out
  out.push_back(0x0a);              // field 1, length-delimited
  put_varint(out, service.size());
  out += service;
  return out;
}

// HealthCheckResponse { ServingStatus status = 1; }: field 1, skipping any other.
bool decode_response(const std::string& in, ServingStatus& status) {
  status = ServingStatus::kUnknown;  // absent field: the default value
  size_t pos = 0;
  while (pos < in.size()) {
    uint64_t key = 0, v = 0;
    if (!get_varint(in, pos, key)) return false;
    switch (key & 7) {
      case 0:  // varint
        if (!get_varint(in, pos, v)) return false;
        if ((key >> 3) == 1) status = static_cast<ServingStatus>(v);
        break;
      case 1: pos += 8; break;
      case 5: pos += 4; break;
      case 2:
        if (!get_varint(in, pos, v) || v > in.size() - pos) return false;
        pos += v;
        break;
      default: return false;
    }
  }
  return pos == in.size();
}

}  // namespace

const char* serving_status_name(ServingStatus s) {
  switch (s) {
    case ServingStatus::kServing: return "SERVING";
    case ServingStatus::kNotServing: return "NOT_SERVING";
    case ServingStatus::kServiceUnknown: return "SERVICE_UNKNOWN";
    default: return "UNKNOWN";
  }
}

HealthReply check_health(const ConnectOptions& o, const std::string& service, double timeout_s) {
  grpc::GenericStub stub(make_channel(o));

  const std::string body = encode_request(service);
  grpc::Slice slice(body);
  grpc::ByteBuffer request(&slice, 1), response;
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() +
                   std::chrono::milliseconds(static_cast<int64_t>(timeout_s * 1000)));
  std::promise<grpc::Status> done;
  stub.UnaryCall(&ctx, "/grpc.health.v1.Health/Check", grpc::StubOptions(), &request, &response,
                 [&](grpc::Status s) { done.set_value(std::move(s)); });
  const grpc::Status s = done.get_future().get();

  HealthReply r;
  r.grpc_code = static_cast<int>(s.error_code());
  if (!s.ok()) {
    r.message = describe(s);
    return r;
  }
  std::vector<grpc::Slice> slices;
  std::string bytes;
  if (response.Dump(&slices).ok())
    for (const auto& sl : slices) bytes.append(reinterpret_cast<const char*>(sl.begin()), sl.size());
  if (!decode_response(bytes, r.status)) {
    r.message = "the reply is not a grpc.health.v1.HealthCheckResponse (" + std::to_string(bytes.size()) +
                " bytes)";
    return r;
  }
  r.reached = true;
  return r;
}

}  // namespace volseg::client

namespace volseg::cli {

struct HealthCommand::Args {
  CLI::App* cmd = nullptr;
  std::string server = "127.0.0.1:50051", service, tls_ca, tls_server_name;
  bool tls = false, quiet = false;
  double timeout_s = 5;
};

HealthCommand::HealthCommand() : args_(std::make_unique<Args>()) {}
HealthCommand::~HealthCommand() = default;

void HealthCommand::add_to(CLI::App& app) {
  Args& a = *args_;
  a.cmd = app.add_subcommand("health",
                             "Ask a volseg-server for grpc.health.v1 status; exit 0 only when SERVING "
                             "(1 otherwise, also when it cannot be reached)");
  a.cmd->add_option("--server", a.server, "volseg-server address HOST:PORT (env VOLSEG_SERVER)")
      ->envname("VOLSEG_SERVER")
      ->capture_default_str();
  a.cmd->add_option("--service", a.service,
                    "Service to ask about, e.g. volseg.v1.Segmentation (\"\": the whole server)");
  a.cmd->add_option("--timeout", a.timeout_s, "Seconds to wait for the answer")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  a.cmd->add_flag("--tls", a.tls, "Connect with TLS, trusting the system roots");
  a.cmd->add_option("--tls-ca", a.tls_ca, "PEM roots to trust, e.g. the server's --tls-cert (implies --tls)")
      ->check(CLI::ExistingFile);
  a.cmd->add_option("--tls-server-name", a.tls_server_name,
                    "Name to check in the server's certificate instead of HOST");
  a.cmd->add_flag("-q,--quiet", a.quiet, "Print nothing on SERVING");
}

std::optional<int> HealthCommand::run() {
  const Args& a = *args_;
  if (!a.cmd || !*a.cmd) return std::nullopt;
  client::ConnectOptions o;
  o.server = a.server;
  o.tls = a.tls || !a.tls_ca.empty();
  o.tls_server_name = a.tls_server_name;
  if (!a.tls_ca.empty()) {
    auto pem = read_file_bytes(a.tls_ca);
    if (!pem) {
      std::fprintf(stderr, "volseg: error: %s\n", pem.error().to_string().c_str());
      return 2;
    }
    o.tls_ca_pem = std::move(*pem);
  }
  const std::string what = a.service.empty() ? a.server : a.server + " (" + a.service + ")";
  const client::HealthReply r = client::check_health(o, a.service, a.timeout_s);
  if (!r.reached) {
    std::fprintf(stderr, "volseg: error: no health answer from %s: %s\n", what.c_str(), r.message.c_str());
    return 1;
  }
  if (r.status != client::ServingStatus::kServing) {
    std::fprintf(stderr, "volseg: error: %s is %s\n", what.c_str(), client::serving_status_name(r.status));
    return 1;
  }
  if (!a.quiet) std::printf("%s: SERVING\n", what.c_str());
  return 0;
}

}  // namespace volseg::cli
