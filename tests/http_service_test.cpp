// The REST face (server/src/http_service.cpp) against clients that misbehave
// or differ: uploads streamed against --max-upload-mb (chunked, announced,
// multipart), the content type rules, a bodiless cancel, 404/405 wording,
// CORS, an event stream's end, clients that vanish mid-upload, during
// admission and mid-download, and requests during shutdown. A real
// volseg-server process; raw sockets where httplib's client would be too polite.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <future>

#include "rest_support.h"

// LeakSanitizer (asan preset): reading 3MF leaks small blocks inside libzip (see service_e2e_test).
extern "C" const char* __lsan_default_suppressions() { return "leak:libzip.so\n"; }

namespace volseg {
namespace {

// One TCP connection that writes exactly what the test says.
class RawHttp {
 public:
  // receive_buffer > 0: a small window, so that the server's writes block on us.
  explicit RawHttp(int port, int receive_buffer = 0) {
    fd_ = socket(AF_INET, SOCK_STREAM, 0);
    if (receive_buffer > 0) setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &receive_buffer, sizeof receive_buffer);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    EXPECT_EQ(connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  }
  ~RawHttp() { close_now(); }

  bool send_all(std::string_view data) {
    while (!data.empty()) {
      const ssize_t n = send(fd_, data.data(), data.size(), MSG_NOSIGNAL);
      if (n <= 0) return false;
      data.remove_prefix(static_cast<size_t>(n));
    }
    return true;
  }
  // Bytes of an answer are waiting (within timeout_ms).
  bool answered(int timeout_ms) {
    pollfd p{fd_, POLLIN, 0};
    return poll(&p, 1, timeout_ms) > 0;
  }
  // One response: status, headers (lower-case names), the Content-Length body; status -1 if none in time.
  struct Response {
    int status = -1;
    std::map<std::string, std::string> headers;
    std::string body;
  };
  Response read_response(double timeout_s = 20) {
    Response r;
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    size_t head_end = std::string::npos, length = 0;
    while (std::chrono::steady_clock::now() < end) {
      if (head_end == std::string::npos && (head_end = buffer_.find("\r\n\r\n")) != std::string::npos) {
        std::istringstream lines(buffer_.substr(0, head_end));
        std::string line;
        std::getline(lines, line);
        r.status = std::stoi(line.substr(9, 3));
        while (std::getline(lines, line)) {
          const auto colon = line.find(':');
          if (colon == std::string::npos) continue;
          std::string name = line.substr(0, colon), value = line.substr(colon + 1);
          for (auto& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
          while (!value.empty() && (value.front() == ' ')) value.erase(0, 1);
          while (!value.empty() && (value.back() == '\r')) value.pop_back();
          r.headers[name] = value;
        }
        length = r.headers.count("content-length") ? std::stoul(r.headers["content-length"]) : 0;
      }
      if (head_end != std::string::npos && buffer_.size() >= head_end + 4 + length) {
        r.body = buffer_.substr(head_end + 4, length);
        buffer_.erase(0, head_end + 4 + length);
        return r;
      }
      if (!answered(100)) continue;
      char buf[65536];
      const ssize_t n = recv(fd_, buf, sizeof buf, 0);
      if (n <= 0) break;
      buffer_.append(buf, static_cast<size_t>(n));
    }
    if (head_end == std::string::npos) r.status = -1;
    return r;
  }
  void close_now() {
    if (fd_ >= 0) close(fd_);
    fd_ = -1;
  }

 private:
  int fd_ = -1;
  std::string buffer_;
};

// VmHWM or VmRSS of a process, KiB.
long proc_kib(pid_t pid, const std::string& field) {
  std::ifstream f("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(f, line);)
    if (line.rfind(field + ":", 0) == 0) return std::stol(line.substr(field.size() + 1));
  return -1;
}

json problem_of(const RawHttp::Response& r) { return json::parse(r.body, nullptr, false); }

size_t jobs_listed(httplib::Client& c) {
  const json j = body_json(c.Get("/v1/jobs"));
  return j.contains("jobs") ? j["jobs"].size() : 0;
}

TEST(HttpService, ChunkedUploadOverTheLimitIsRefusedWhileItStreams) {
  // Before: 200 MiB chunked against a 64 MiB limit, server RSS 23 -> 285 MB, then 415.
  const fs::path dir = test::temp_dir();
  RestServer server({"--max-upload-mb", "4"}, dir);
  auto c = server.client();
  ASSERT_EQ(c.Get("/healthz")->status, 200);
  const long before = proc_kib(server.process().pid(), "VmHWM");
  RawHttp raw(server.port());
  ASSERT_TRUE(raw.send_all("POST /v1/jobs?input_format=drc HTTP/1.1\r\nHost: x\r\n"
                           "Transfer-Encoding: chunked\r\n\r\n"));
  const std::string chunk(64 * 1024, 'x');
  char size_line[32];
  std::snprintf(size_line, sizeof size_line, "%zx\r\n", chunk.size());
  size_t sent = 0;
  while (sent < (64u << 20) && !raw.answered(0)) {
    if (!raw.send_all(size_line + chunk + "\r\n")) break;
    sent += chunk.size();
  }
  const auto r = raw.read_response();
  ASSERT_EQ(r.status, 413) << r.body << server.log();
  EXPECT_EQ(problem_of(r).value("code", ""), "UPLOAD_TOO_LARGE") << r.body;
  EXPECT_LT(sent, 16u << 20) << "the server read on past the limit";
  // The server held at most the limit (4 MiB) and a little besides.
  EXPECT_LT(proc_kib(server.process().pid(), "VmHWM") - before, 12 * 1024);
  EXPECT_EQ(jobs_listed(c), 0u);
}

TEST(HttpService, AnnouncedLengthOverTheLimitIsRefusedBeforeTheBody) {
  const fs::path dir = test::temp_dir();
  RestServer server({"--max-upload-mb", "4"}, dir);
  {
    // Before: the server read (and dropped) all 200 MB before its 413; here none is sent.
    RawHttp raw(server.port());
    ASSERT_TRUE(raw.send_all("POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Type: application/x-draco\r\n"
                             "Content-Length: 209715200\r\n\r\n"));
    const auto r = raw.read_response();
    ASSERT_EQ(r.status, 413) << server.log();
    EXPECT_EQ(problem_of(r).value("code", ""), "UPLOAD_TOO_LARGE");
    EXPECT_NE(problem_of(r).value("detail", "").find("Content-Length announces 209715200 bytes"), std::string::npos)
        << r.body;
  }
  {
    // Expect: 100-continue (curl's default above 1 MB): 413 instead of 100.
    RawHttp raw(server.port());
    ASSERT_TRUE(raw.send_all("POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Type: application/x-draco\r\n"
                             "Expect: 100-continue\r\nContent-Length: 209715200\r\n\r\n"));
    const auto r = raw.read_response();
    EXPECT_EQ(r.status, 413) << r.body;
  }
  auto c = server.client();
  EXPECT_EQ(c.Get("/healthz")->status, 200);
}

TEST(HttpService, ContentTypeRules) {
  const fs::path dir = test::temp_dir();
  RestServer server({}, dir);
  auto c = server.client();
  const std::string drc = sphere_drc();
  ASSERT_GT(drc.size(), 8192u);  // over httplib's form limit, which gave 413 before
  // curl --data-binary's default type: ?input_format= wins over it.
  auto r = submit(c, drc, "input_format=drc&discretize.target_tets=3000", {}, "application/x-www-form-urlencoded");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 202) << r->body;
  // Without input_format a form type is no mesh type.
  expect_problem(submit(c, drc, "", {}, "application/x-www-form-urlencoded"), 415, "UNSUPPORTED_MEDIA_TYPE",
                 "application/x-www-form-urlencoded");
  // text/plain is not listed: 415 (it was read as OBJ).
  expect_problem(submit(c, "v 0 0 0\n", "", {}, "text/plain"), 415, "UNSUPPORTED_MEDIA_TYPE", "text/plain");
}

TEST(HttpService, BodilessCancelAndTheWordingOf404And405) {
  const fs::path dir = test::temp_dir();
  RestServer server({"--workers", "1"}, dir);
  auto c = server.client();
  auto s = submit(c, sphere_drc());
  ASSERT_TRUE(s && s->status == 202) << (s ? s->body : "");
  const std::string id = body_json(s).value("id", "");
  {
    // No body, no Content-Length (before: 400 "the HTTP request was refused (400)").
    RawHttp raw(server.port());
    ASSERT_TRUE(raw.send_all("POST /v1/jobs/" + id + ":cancel HTTP/1.1\r\nHost: x\r\n\r\n"));
    const auto r = raw.read_response();
    EXPECT_EQ(r.status, 200) << r.body;
    // The connection stays usable.
    ASSERT_TRUE(raw.send_all("GET /v1/jobs/" + id + " HTTP/1.1\r\nHost: x\r\n\r\n"));
    EXPECT_EQ(raw.read_response().status, 200);
  }
  // A small body is ignored.
  auto with_body = c.Post(("/v1/jobs/" + id + ":cancel").c_str(), "{}", "application/json");
  ASSERT_TRUE(with_body);
  EXPECT_EQ(with_body->status, 200) << with_body->body;
  ASSERT_TRUE(wait_state(c, id, "CANCELLED") || wait_state(c, id, "SUCCEEDED"));

  auto s2 = submit(c, sphere_drc());
  const std::string done = body_json(s2).value("id", "");
  ASSERT_TRUE(wait_state(c, done, "SUCCEEDED")) << server.log();
  auto part = c.Get(("/v1/jobs/" + done + "/parts/99").c_str());
  expect_problem(part, 404, "PART_NOT_FOUND", "has no part '99'");
  EXPECT_EQ(body_json(part).value("title", ""), "No such part");
  expect_problem(c.Get("/v1/jobs/nope"), 404, "JOB_NOT_FOUND");
  auto del = c.Delete(("/v1/jobs/" + done).c_str());
  expect_problem(del, 405, "METHOD_NOT_ALLOWED", "DELETE");
  EXPECT_EQ(del->get_header_value("Allow"), "GET");
  expect_problem(c.Put("/v1/jobs", "", "text/plain"), 405, "METHOD_NOT_ALLOWED");
  EXPECT_EQ(c.Put("/v1/jobs", "", "text/plain")->get_header_value("Allow"), "POST, GET");
  expect_problem(c.Get("/v2/nothing"), 404, "NO_SUCH_ROUTE");
}

TEST(HttpService, CorsOnlyWithTheFlag) {
  const fs::path dir = test::temp_dir();
  fs::create_directories(dir / "off");
  fs::create_directories(dir / "on");
  {
    RestServer off({}, dir / "off");
    auto c = off.client();
    auto r = c.Get("/healthz", {{"Origin", "https://farm.example"}});
    ASSERT_TRUE(r);
    EXPECT_FALSE(r->has_header("Access-Control-Allow-Origin"));
    auto pre = c.Options("/v1/jobs", {{"Origin", "https://farm.example"}, {"Access-Control-Request-Method", "POST"}});
    ASSERT_TRUE(pre);
    EXPECT_NE(pre->status, 204);
    EXPECT_FALSE(pre->has_header("Access-Control-Allow-Methods"));
  }
  RestServer on({"--cors-origin", "https://farm.example"}, dir / "on");
  auto c = on.client();
  const httplib::Headers origin = {{"Origin", "https://farm.example"}};
  auto pre = c.Options("/v1/jobs", {{"Origin", "https://farm.example"},
                                    {"Access-Control-Request-Method", "POST"},
                                    {"Access-Control-Request-Headers", "content-type, idempotency-key"}});
  ASSERT_TRUE(pre);
  EXPECT_EQ(pre->status, 204);
  EXPECT_EQ(pre->get_header_value("Access-Control-Allow-Origin"), "https://farm.example");
  EXPECT_NE(pre->get_header_value("Access-Control-Allow-Methods").find("POST"), std::string::npos);
  EXPECT_NE(pre->get_header_value("Access-Control-Allow-Headers").find("Idempotency-Key"), std::string::npos);
  // Every answer carries it, errors and submits too; Location is readable by the page.
  auto missing = c.Get("/v1/jobs/nope", origin);
  EXPECT_EQ(missing->get_header_value("Access-Control-Allow-Origin"), "https://farm.example");
  auto s = submit(c, sphere_drc(), "discretize.target_tets=3000", origin);
  ASSERT_TRUE(s && s->status == 202);
  EXPECT_EQ(s->get_header_value("Access-Control-Allow-Origin"), "https://farm.example");
  EXPECT_NE(s->get_header_value("Access-Control-Expose-Headers").find("Location"), std::string::npos);
  auto unknown = c.Options("/nothing", origin);
  EXPECT_EQ(unknown->status, 404);
}

TEST(HttpService, FinishedStreamTellsAReconnectingClientToStop) {
  const fs::path dir = test::temp_dir();
  RestServer server({}, dir);
  auto c = server.client();
  const std::string id = body_json(submit(c, sphere_drc())).value("id", "");
  ASSERT_TRUE(wait_state(c, id, "SUCCEEDED")) << server.log();
  // A first request for a finished job's events gets its final event...
  int status = 0;
  const auto events = read_events(c, id, {}, nullptr, &status);
  EXPECT_EQ(status, 200);
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0].data.value("state", ""), "SUCCEEDED");
  // ...an EventSource reconnecting afterwards (it sends the last id) gets 204: stop.
  auto again = c.Get(("/v1/jobs/" + id + "/events").c_str(), {{"Last-Event-ID", "1"}});
  ASSERT_TRUE(again);
  EXPECT_EQ(again->status, 204);
  EXPECT_TRUE(again->body.empty());
}

TEST(HttpService, ClientVanishingMidUploadMidAdmissionAndMidFetch) {
  const fs::path dir = test::temp_dir();
  RestServer server({"--workers", "1", "--log-level", "debug"}, dir);
  auto c = server.client();
  {
    // Mid-upload: 1 MiB of an announced 8 MiB, then gone.
    RawHttp raw(server.port());
    ASSERT_TRUE(raw.send_all("POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Type: application/x-draco\r\n"
                             "Content-Length: 8388608\r\n\r\n" + std::string(1 << 20, 'x')));
  }
  {
    // During admission: the whole body of a large mesh, then gone at once.
    // The validation is cancelled and no job is made.
    const std::string big = sphere_drc(7);  // 327,680 faces
    RawHttp raw(server.port());
    ASSERT_TRUE(raw.send_all("POST /v1/jobs?discretize.target_tets=3000 HTTP/1.1\r\nHost: x\r\n"
                             "Content-Type: application/x-draco\r\nContent-Length: " +
                             std::to_string(big.size()) + "\r\n\r\n" + big));
  }
  std::string log;
  for (int i = 0; i < 200 && log.find("CLIENT_GONE") == std::string::npos; ++i) {
    std::this_thread::sleep_for(50ms);
    log = server.log();
  }
  EXPECT_NE(log.find("CLIENT_GONE"), std::string::npos) << log;
  EXPECT_EQ(jobs_listed(c), 0u) << server.log();

  // Mid-fetch: a part's first bytes, then gone; the server serves the next client in full.
  const std::string id = body_json(submit(c, sphere_drc(5), "discretize.target_tets=20000")).value("id", "");
  ASSERT_TRUE(wait_state(c, id, "SUCCEEDED")) << server.log();
  for (int i = 0; i < 3; ++i) {
    RawHttp raw(server.port(), 4096);
    ASSERT_TRUE(raw.send_all("GET /v1/jobs/" + id + "/parts/0?format=stl HTTP/1.1\r\nHost: x\r\n\r\n"));
    ASSERT_TRUE(raw.answered(10'000));
    std::this_thread::sleep_for(100ms);  // the server blocks writing into our full window; then we are gone
  }
  auto whole = c.Get(("/v1/jobs/" + id + "/parts/0?format=stl").c_str());
  ASSERT_TRUE(whole && whole->status == 200);
  expect_solid(whole->body, MeshFormat::kStl);
  EXPECT_EQ(c.Get("/healthz")->status, 200);
}

TEST(HttpService, RequestsDuringShutdownAllEnd) {
  // Submitters and readers keep going through SIGTERM: every request ends
  // (answered, or the connection refused), and the server exits 0.
  const fs::path dir = test::temp_dir();
  RestServer server({"--workers", "1"}, dir);
  const std::string drc = sphere_drc();
  std::atomic<bool> stop{false};
  std::atomic<int> answered{0}, accepted{0};
  auto client = [&](bool submits) {
    auto c = server.client();
    c.set_read_timeout(30, 0);
    while (!stop) {
      auto r = submits ? submit(c, drc) : c.Get("/v1/jobs");
      if (!r) {
        std::this_thread::sleep_for(10ms);
        continue;
      }
      answered++;
      if (submits && r->status == 202) accepted++;
      const std::set<int> expected = {200, 202, 503};
      EXPECT_TRUE(expected.count(r->status)) << r->status << " " << r->body;
    }
  };
  std::vector<std::future<void>> clients;
  for (int i = 0; i < 4; ++i) clients.push_back(std::async(std::launch::async, client, i < 3));
  while (accepted < 3) std::this_thread::sleep_for(10ms);
  server.process().signal(SIGTERM);
  EXPECT_EQ(server.process().wait(120), 0) << server.log();
  stop = true;
  for (auto& f : clients) ASSERT_EQ(f.wait_for(60s), std::future_status::ready) << "a request hangs";
  EXPECT_GT(answered.load(), 3);
}

}  // namespace
}  // namespace volseg
