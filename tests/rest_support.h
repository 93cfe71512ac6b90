// Helpers of the REST tests (rest_e2e_test, http_service_test): a real
// volseg-server process with --http-listen 127.0.0.1:0, driven by httplib's
// client; problem+json, event stream and metrics readers.
#pragma once

#include <gtest/gtest.h>
#include <httplib.h>
#include <openssl/sha.h>

#include <chrono>
#include <functional>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "server_process.h"
#include "test_support.h"
#include "volseg/fixtures.h"
#include "volseg/io.h"

namespace volseg {

using namespace std::chrono_literals;
using nlohmann::json;
namespace fs = std::filesystem;

// volseg-server with the REST face on a free port.
class RestServer {
 public:
  RestServer(std::vector<std::string> flags, const fs::path& dir) {
    std::vector<std::string> argv = {VOLSEG_SERVER_PATH, "--listen", "127.0.0.1:0", "--http-listen", "127.0.0.1:0"};
    argv.insert(argv.end(), flags.begin(), flags.end());
    process_ = std::make_unique<Process>(argv, dir / "server.log");
    const std::string grpc_line = process_->read_line(20), http_line = process_->read_line(5);
    const std::string g = "volseg-server listening on ", h = "volseg-server http listening on ";
    EXPECT_EQ(grpc_line.rfind(g, 0), 0u) << grpc_line << "\n" << process_->stderr_text();
    EXPECT_EQ(http_line.rfind(h, 0), 0u) << http_line << "\n" << process_->stderr_text();
    if (grpc_line.rfind(g, 0) == 0) grpc_ = grpc_line.substr(g.size());
    if (http_line.rfind(h, 0) == 0) port_ = std::stoi(http_line.substr(http_line.rfind(':') + 1));
  }
  int port() const { return port_; }
  const std::string& grpc_address() const { return grpc_; }
  Process& process() { return *process_; }
  std::string log() const { return process_->stderr_text(); }

  httplib::Client client() const {
    httplib::Client c("127.0.0.1", port_);
    c.set_read_timeout(60, 0);
    c.set_connection_timeout(5, 0);
    return c;
  }

 private:
  std::unique_ptr<Process> process_;
  std::string grpc_;
  int port_ = 0;
};

inline std::string sphere_drc(int subdivisions = 3) {
  WriteOptions wo;
  wo.draco_position_bits = -1;
  auto bytes = write_mesh_to_memory(fixtures::sphere_with_cap(25, subdivisions), MeshFormat::kDraco, wo);
  EXPECT_TRUE(bytes.ok());
  return bytes.ok() ? bytes.value() : std::string();
}

inline std::string sha256_hex(const std::string& bytes) {
  unsigned char d[SHA256_DIGEST_LENGTH];
  SHA256(reinterpret_cast<const unsigned char*>(bytes.data()), bytes.size(), d);
  static const char* digits = "0123456789abcdef";
  std::string s;
  for (unsigned char b : d) {
    s.push_back(digits[b >> 4]);
    s.push_back(digits[b & 15]);
  }
  return s;
}

inline std::string url_encode(const std::string& text) {
  std::string out;
  for (unsigned char ch : text) {
    if (std::isalnum(ch) || ch == '-' || ch == '_' || ch == '.') {
      out.push_back(static_cast<char>(ch));
    } else {
      char buf[4];
      std::snprintf(buf, sizeof buf, "%%%02X", ch);
      out += buf;
    }
  }
  return out;
}

inline json body_json(const httplib::Result& r) {
  if (!r) return json();
  return json::parse(r->body, nullptr, false);
}

// A problem+json answer with this status and code, whose detail contains `detail`.
inline void expect_problem(const httplib::Result& r, int status, const std::string& code, const std::string& detail = "") {
  ASSERT_TRUE(r) << "no response for " << code;
  EXPECT_EQ(r->status, status) << r->body;
  EXPECT_EQ(r->get_header_value("Content-Type"), "application/problem+json") << r->body;
  const json j = body_json(r);
  ASSERT_TRUE(j.is_object()) << r->body;
  EXPECT_EQ(j.value("status", 0), status);
  EXPECT_EQ(j.value("code", ""), code) << r->body;
  EXPECT_EQ(j.value("type", ""), "urn:volseg:problem:" + code);
  EXPECT_FALSE(j.value("title", "").empty());
  EXPECT_NE(j.value("detail", "").find(detail), std::string::npos) << r->body;
}

template <class Client>
httplib::Result submit(Client& c, const std::string& body, const std::string& query = "discretize.target_tets=3000",
                       httplib::Headers headers = {}, const std::string& type = "application/x-draco") {
  return c.Post(("/v1/jobs?" + query).c_str(), headers, body, type.c_str());
}

template <class Client>
inline json get_job(Client& c, const std::string& id, const httplib::Headers& h = {}) {
  return body_json(c.Get(("/v1/jobs/" + id).c_str(), h));
}

// Polls until the job is in `state` (or 60 s).
template <class Client>
inline bool wait_state(Client& c, const std::string& id, const std::string& state) {
  for (int i = 0; i < 600; ++i) {
    if (get_job(c, id).value("state", "") == state) return true;
    std::this_thread::sleep_for(100ms);
  }
  return false;
}

struct SseEvent {
  std::string kind;
  json data;
};

// The events of /v1/jobs/{id}/events until the stream ends (or `stop` says so).
template <class Client>
std::vector<SseEvent> read_events(Client& c, const std::string& id, httplib::Headers headers = {},
                                  std::function<bool(const std::vector<SseEvent>&)> stop = nullptr,
                                  int* status = nullptr) {
  std::vector<SseEvent> events;
  std::string buffer;
  auto r = c.Get(("/v1/jobs/" + id + "/events").c_str(), headers, [&](const char* data, size_t n) {
    buffer.append(data, n);
    for (size_t end; (end = buffer.find("\n\n")) != std::string::npos;) {
      const std::string block = buffer.substr(0, end);
      buffer.erase(0, end + 2);
      SseEvent e;
      std::istringstream lines(block);
      for (std::string line; std::getline(lines, line);) {
        if (line.rfind("event: ", 0) == 0) e.kind = line.substr(7);
        if (line.rfind("data: ", 0) == 0) e.data = json::parse(line.substr(6), nullptr, false);
      }
      if (!e.kind.empty()) events.push_back(std::move(e));
    }
    return !(stop && stop(events));
  });
  if (status) *status = r ? r->status : -1;
  return events;
}

// One series of a Prometheus text exposition ("name{l=\"v\"}"), -1 when absent.
inline double metric(const std::string& text, const std::string& series) {
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);)
    if (line.rfind(series + " ", 0) == 0) return std::stod(line.substr(series.size() + 1));
  return -1;
}

template <class Client>
inline std::string metrics_text(Client& c) {
  auto r = c.Get("/metrics");
  EXPECT_TRUE(r && r->status == 200);
  return r ? r->body : "";
}

// Closed, manifold, consistently oriented and enclosing a positive volume.
inline void expect_solid(const std::string& bytes, MeshFormat format) {
  auto m = read_mesh_from_memory(bytes, format);
  ASSERT_TRUE(m.ok()) << format_name(format) << ": " << m.error().to_string();
  EXPECT_TRUE(test::topology(m->mesh).closed_manifold_oriented()) << format_name(format);
  EXPECT_GT(signed_volume(m->mesh), 0) << format_name(format);
}

}  // namespace volseg
