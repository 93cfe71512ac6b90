// The processes of a multi-process volseg on one Redis for the process tests
// (redis_e2e_test, redis_netns_test): front ends (volseg-server --workers 0)
// and workers (volseg-worker), each a child process with its log in the test's
// directory, driven by the `volseg` command line and the REST face.
#pragma once

#include <httplib.h>
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "redis_process.h"
#include "server_process.h"

namespace volseg::test {

// How fast a dead worker is noticed in these tests (--visibility-s).
inline constexpr const char* kVisibility = "2";

class FrontEnd {
 public:
  // prefix: argv before the program (e.g. ip netns exec NS); listen: the host to bind.
  FrontEnd(const std::string& store, const std::filesystem::path& log, std::vector<std::string> prefix = {},
           const std::string& listen = "127.0.0.1") {
    std::vector<std::string> argv = prefix;
    argv.insert(argv.end(), {VOLSEG_SERVER_PATH, "--listen", listen + ":0", "--http-listen", listen + ":0", "--store",
                             store, "--workers", "0", "--visibility-s", kVisibility, "--log-json"});
    process_ = std::make_unique<Process>(argv, log);
    grpc_ = after(process_->read_line(20), "volseg-server listening on ");
    http_ = after(process_->read_line(20), "volseg-server http listening on ");
  }
  const std::string& grpc() const { return grpc_; }
  const std::string& http() const { return http_; }
  Process& process() { return *process_; }
  std::string log() const { return process_->stderr_text(); }

  // GET path on the REST face: status and body (status -1: no answer).
  std::pair<int, std::string> get(const std::string& path, const httplib::Headers& headers = {}) const {
    const auto colon = http_.rfind(':');
    httplib::Client c(http_.substr(0, colon), std::stoi(http_.substr(colon + 1)));
    c.set_read_timeout(10, 0);
    auto r = c.Get(path, headers);
    if (!r) return {-1, ""};
    return {r->status, r->body};
  }
  // The job's state name ("SUCCEEDED" ...), or "" when it cannot be read.
  std::string state(const std::string& id) const {
    auto [status, body] = get("/v1/jobs/" + id);
    if (status != 200) return "";
    auto j = nlohmann::json::parse(body, nullptr, false);
    if (!j.is_object() || !j.contains("state")) return "";
    std::string s = j["state"];
    return s.rfind("JOB_STATE_", 0) == 0 ? s.substr(10) : s;
  }

 private:
  static std::string after(const std::string& line, const std::string& prefix) {
    EXPECT_EQ(line.rfind(prefix, 0), 0u) << "'" << line << "'";
    return line.rfind(prefix, 0) == 0 ? line.substr(prefix.size()) : std::string();
  }
  std::unique_ptr<Process> process_;
  std::string grpc_, http_;
};

class Worker {
 public:
  Worker(const std::string& store, const std::filesystem::path& log, std::vector<std::string> prefix = {}) {
    std::vector<std::string> argv = prefix;
    argv.insert(argv.end(), {VOLSEG_WORKER_PATH, "--store", store, "--workers", "1", "--visibility-s", kVisibility,
                             "--log-json"});
    process_ = std::make_unique<Process>(argv, log);
    const std::string line = process_->read_line(20);
    EXPECT_EQ(line.rfind("volseg-worker running", 0), 0u) << "'" << line << "'\n" << process_->stderr_text();
  }
  Process& process() { return *process_; }
  std::string log() const { return process_->stderr_text(); }

 private:
  std::unique_ptr<Process> process_;
};

// How often tests ask the processes of a cluster (test::eventually's poll).
inline constexpr std::chrono::milliseconds kClusterPoll{50};

// `volseg submit FILE --detach` to a front end: the job id, or "" (with the reason in the test's output).
inline std::string submit_detached(const std::string& file, const std::string& server, uint64_t tets) {
  CliRun r = volseg_cli("submit " + file + " --server " + server + " --detach -q --target-tets " + std::to_string(tets));
  EXPECT_EQ(r.code, 0) << r.err;
  std::string id = r.out;
  while (!id.empty() && (id.back() == '\n' || id.back() == '\r')) id.pop_back();
  return r.code == 0 ? id : std::string();
}

}  // namespace volseg::test
