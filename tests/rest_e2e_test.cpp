// End to end, the REST face: a real volseg-server process with --http-listen
// 127.0.0.1:0 (the printed port), driven by httplib's client; the gRPC face
// through the `volseg` command line where a test crosses faces.
#include <gtest/gtest.h>
#include <httplib.h>
#include <openssl/sha.h>

#include <atomic>
#include <chrono>
#include <map>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <thread>

#include "http_routes.h"
#include "rest_support.h"
#include "server_process.h"
#include "test_support.h"
#include "volseg/fixtures.h"
#include "volseg/io.h"

// LeakSanitizer (asan preset): reading 3MF leaks small blocks inside libzip (see service_e2e_test).
extern "C" const char* __lsan_default_suppressions() { return "leak:libzip.so\n"; }

namespace volseg {
namespace {

TEST(RestE2E, RoutesMatchTheOpenApiDocument) {
  // Every (method, path) of docs/openapi.yaml's paths, from its two-space and four-space keys.
  std::ifstream f(std::string(VOLSEG_SOURCE_DIR) + "/docs/openapi.yaml");
  ASSERT_TRUE(f) << "docs/openapi.yaml";
  std::set<std::pair<std::string, std::string>> documented, served;
  bool in_paths = false;
  std::string path;
  const std::regex path_key(R"(^  (/[^:]*(:[a-z]+)?):\s*$)"), method_key(R"(^    (get|post|put|delete|patch):\s*$)");
  for (std::string line; std::getline(f, line);) {
    if (!line.empty() && line[0] != ' ') in_paths = line.rfind("paths:", 0) == 0;
    if (!in_paths) continue;
    std::smatch m;
    if (std::regex_match(line, m, path_key)) path = m[1];
    else if (std::regex_match(line, m, method_key)) {
      std::string method = m[1];
      for (auto& ch : method) ch = static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
      documented.insert({method, path});
    }
  }
  for (const auto& r : server::kHttpRoutes) served.insert({std::string(r.method), std::string(r.path)});
  EXPECT_EQ(documented, served);
  EXPECT_EQ(served.size(), server::kHttpRoutes.size());
}

TEST(RestE2E, HelpNamesTheHttpFlags) {
  const fs::path dir = test::temp_dir();
  Process p({VOLSEG_SERVER_PATH, "--help"}, dir / "err.txt");
  const std::string help = p.read_all(10);
  EXPECT_EQ(p.wait(10), 0);
  for (const char* flag : {"--http-listen", "--http-threads"}) EXPECT_NE(help.find(flag), std::string::npos) << flag;
  Process bad({VOLSEG_SERVER_PATH, "--http-listen", "127.0.0.1:99999"}, dir / "err2.txt");
  EXPECT_EQ(bad.wait(10), 1);  // cannot start
  EXPECT_NE(bad.stderr_text().find("--http-listen"), std::string::npos) << bad.stderr_text();
}

TEST(RestE2E, SubmitWatchFetchAcrossBothFaces) {
  const fs::path dir = test::temp_dir();
  RestServer server({"--workers", "1"}, dir);
  auto c = server.client();
  EXPECT_EQ(c.Get("/healthz")->status, 200);
  EXPECT_EQ(c.Get("/readyz")->status, 200);
  const double accepted_before = metric(metrics_text(c), "volseg_jobs_accepted_total{api=\"http\"}");
  EXPECT_EQ(accepted_before, 0);

  const std::string mesh = sphere_drc(3);
  auto r = submit(c, mesh,
                  "discretize.target_tets=3000&seed=5&client_label=rest-e2e&smoothing.method=fairing"
                  "&extraction.max_splits=4&discretize.radius_edge_ratio=2.5&partition.thin_walls=false"
                  "&extraction.flips=false&extraction.trim=true&partition.interface=staircase");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 202) << r->body;
  const json job = body_json(r);
  const std::string id = job.value("id", "");
  ASSERT_FALSE(id.empty());
  EXPECT_EQ(r->get_header_value("Location"), "/v1/jobs/" + id);
  EXPECT_EQ(job["options"]["discretize"]["target_tets"], "3000");  // uint64 as a string (proto3 JSON)
  EXPECT_EQ(job["options"]["smoothing"]["method"], "SMOOTHING_FAIRING");
  EXPECT_EQ(job["options"]["extraction"]["max_splits"], 4);
  EXPECT_EQ(job["options"]["discretize"]["radius_edge_ratio"], 2.5);
  EXPECT_EQ(job["options"]["partition"]["thin_walls"], false);
  EXPECT_EQ(job["options"]["extraction"]["flips"], false);
  EXPECT_EQ(job["options"]["extraction"]["trim"], true);
  EXPECT_EQ(job["options"]["partition"]["interface"], "INTERFACE_STAIRCASE");
  EXPECT_EQ(job.value("client_label", ""), "rest-e2e");

  // Events until the final state: states in life-cycle order, progress within [0, 1].
  const auto events = read_events(c, id);
  ASSERT_FALSE(events.empty());
  std::vector<std::string> states;
  for (const auto& e : events) {
    const double p = e.data.value("progress", -1.0);
    EXPECT_GE(p, 0);
    EXPECT_LE(p, 1);
    if (e.kind == "state") states.push_back(e.data.value("state", ""));
  }
  ASSERT_FALSE(states.empty());
  EXPECT_EQ(states.back(), "SUCCEEDED") << server.log();
  EXPECT_TRUE(events.back().data.contains("result"));
  for (size_t i = 1; i < states.size(); ++i) EXPECT_NE(states[i], states[i - 1]);

  // The job as GET shows it, and as the gRPC face shows it.
  const json done = get_job(c, id);
  EXPECT_EQ(done.value("state", ""), "SUCCEEDED");
  const size_t parts = done["result"]["parts"].size();
  ASSERT_GE(parts, 2u);
  CliRun g = volseg_cli("jobs get " + id + " --server " + server.grpc_address() + " --json");
  EXPECT_EQ(g.code, 0) << g.err;
  EXPECT_NE(g.out.find("SUCCEEDED"), std::string::npos) << g.out;

  auto rep = c.Get(("/v1/jobs/" + id + "/report").c_str());
  ASSERT_TRUE(rep && rep->status == 200);
  const json report = body_json(rep);
  EXPECT_EQ(report["parts"].size(), parts);
  EXPECT_TRUE(report.contains("timings_s"));
  // The query parameter reached TetGen (-q) through to_core(), as the gRPC field does.
  EXPECT_EQ(report["parameters"]["discretize"]["radius_edge_ratio"], 2.5);
  EXPECT_NE(report.value("tetgen_switches", "").find("q2.5"), std::string::npos) << report.dump();

  // Each format parses back into a closed solid; Draco is the stored bytes (ETag = SHA-256).
  for (const char* fmt : {"stl", "3mf", "drc"}) {
    auto p = c.Get(("/v1/jobs/" + id + "/parts/1?format=" + fmt).c_str());
    ASSERT_TRUE(p);
    ASSERT_EQ(p->status, 200) << fmt << " " << p->body;
    EXPECT_EQ(p->get_header_value("Accept-Ranges"), "bytes");
    expect_solid(p->body, parse_format(fmt));
    const std::string digest = sha256_hex(p->body);
    EXPECT_EQ(p->get_header_value("ETag"), "\"" + digest + "\"") << fmt;
  }
  const std::string drc = c.Get(("/v1/jobs/" + id + "/parts/0").c_str())->body;  // drc by default
  ASSERT_GT(drc.size(), 100u);

  // A partial range, a suffix range, an unsatisfiable one, and If-Range with a stale tag.
  auto part = c.Get(("/v1/jobs/" + id + "/parts/0").c_str(), {{"Range", "bytes=10-99"}});
  ASSERT_TRUE(part);
  EXPECT_EQ(part->status, 206);
  EXPECT_EQ(part->get_header_value("Content-Range"), "bytes 10-99/" + std::to_string(drc.size()));
  EXPECT_EQ(part->body, drc.substr(10, 90));
  part = c.Get(("/v1/jobs/" + id + "/parts/0").c_str(), {{"Range", "bytes=-7"}});
  EXPECT_EQ(part->status, 206);
  EXPECT_EQ(part->body, drc.substr(drc.size() - 7));
  part = c.Get(("/v1/jobs/" + id + "/parts/0").c_str(), {{"Range", "bytes=" + std::to_string(drc.size()) + "-"}});
  expect_problem(part, 416, "RANGE_NOT_SATISFIABLE");
  EXPECT_EQ(part->get_header_value("Content-Range"), "bytes */" + std::to_string(drc.size()));
  part = c.Get(("/v1/jobs/" + id + "/parts/0").c_str(), {{"Range", "bytes=0-9"}, {"If-Range", "\"stale\""}});
  EXPECT_EQ(part->status, 200);
  EXPECT_EQ(part->body, drc);

  // The gRPC face's job is visible here, and both are in the list.
  std::ofstream(dir / "in.drc", std::ios::binary) << mesh;
  CliRun s = volseg_cli("submit " + (dir / "in.drc").string() + " --server " + server.grpc_address() +
                        " --detach -q --target-tets 3000 --radius-edge-ratio 2");
  ASSERT_EQ(s.code, 0) << s.err;
  const std::string grpc_id = s.out.substr(0, s.out.find('\n'));
  const auto grpc_events = read_events(c, grpc_id);
  ASSERT_FALSE(grpc_events.empty());
  EXPECT_EQ(grpc_events.back().data.value("state", ""), "SUCCEEDED");
  EXPECT_EQ(get_job(c, grpc_id)["options"]["discretize"]["radius_edge_ratio"], 2.0);  // submit --radius-edge-ratio
  const json list = body_json(c.Get("/v1/jobs?page_size=1"));
  ASSERT_EQ(list["jobs"].size(), 1u);
  EXPECT_EQ(list["jobs"][0].value("id", ""), id);
  const std::string token = list.value("next_page_token", "");
  ASSERT_FALSE(token.empty());
  const json page2 = body_json(c.Get(("/v1/jobs?page_size=1&page_token=" + token).c_str()));
  ASSERT_EQ(page2["jobs"].size(), 1u);
  EXPECT_EQ(page2["jobs"][0].value("id", ""), grpc_id);
  EXPECT_EQ(body_json(c.Get("/v1/jobs?state=succeeded"))["jobs"].size(), 2u);

  // The counters moved.
  const std::string m = metrics_text(c);
  EXPECT_EQ(metric(m, "volseg_jobs_accepted_total{api=\"http\"}"), 1);
  EXPECT_EQ(metric(m, "volseg_jobs_accepted_total{api=\"grpc\"}"), 1);
  EXPECT_EQ(metric(m, "volseg_received_bytes_total{api=\"http\"}"), static_cast<double>(mesh.size()));
  EXPECT_EQ(metric(m, "volseg_jobs{state=\"succeeded\"}"), 2);
  EXPECT_EQ(metric(m, "volseg_jobs{state=\"queued\"}"), 0);
  EXPECT_EQ(metric(m, "volseg_jobs_finished_total{outcome=\"succeeded\"}"), 2);
  EXPECT_GE(metric(m, "volseg_stage_duration_seconds_count{stage=\"tetrahedralize\"}"), 2);
  EXPECT_GT(metric(m, "volseg_sent_bytes_total{api=\"http\"}"), static_cast<double>(drc.size()));
  EXPECT_GT(metric(m, "volseg_worker_busy_seconds_total"), 0);
  EXPECT_EQ(metric(m, "volseg_workers"), 1);
  EXPECT_EQ(metric(m, "volseg_requests_rejected_total{api=\"http\",reason=\"RANGE_NOT_SATISFIABLE\"}"), 1);
  EXPECT_GE(metric(m, "volseg_http_requests_total{method=\"GET\",status=\"206\"}"), 2);
}

TEST(RestE2E, IdempotencyKeyReturnsTheSameJob) {
  const fs::path dir = test::temp_dir();
  RestServer server({"--workers", "1"}, dir);
  auto c = server.client();
  const std::string mesh = sphere_drc(3);
  auto a = submit(c, mesh, "discretize.target_tets=3000", {{"Idempotency-Key", "order-17"}});
  ASSERT_TRUE(a && a->status == 202) << (a ? a->body : "");
  // The same key again: the same job, 200, and the body is not even needed.
  auto b = submit(c, "not a mesh", "discretize.target_tets=3000", {{"Idempotency-Key", "order-17"}});
  ASSERT_TRUE(b);
  EXPECT_EQ(b->status, 200) << b->body;
  EXPECT_EQ(body_json(b).value("id", ""), body_json(a).value("id", ""));
  EXPECT_EQ(b->get_header_value("Location"), a->get_header_value("Location"));
  // Options as JSON name the same options.
  auto j = submit(c, mesh, "options=" + url_encode(R"({"discretize":{"target_tets":3000}})"),
                  {{"Idempotency-Key", "order-17"}});
  EXPECT_EQ(j->status, 200) << j->body;
  // Other options: refused.
  expect_problem(submit(c, mesh, "discretize.target_tets=4000", {{"Idempotency-Key", "order-17"}}), 409,
                 "IDEMPOTENCY_KEY_REUSED");
  EXPECT_EQ(body_json(c.Get("/v1/jobs"))["jobs"].size(), 1u);
  expect_problem(submit(c, mesh, "", {{"Idempotency-Key", std::string(129, 'k')}}), 400, "BAD_REQUEST", "129 bytes");
}

TEST(RestE2E, OtherFormatsAndMultipart) {
  const fs::path dir = test::temp_dir();
  RestServer server({"--workers", "1"}, dir);
  auto c = server.client();
  const AttributedMesh sphere = fixtures::sphere_with_cap(25, 3);
  // PLY named by its Content-Type; STL recognised from its bytes.
  auto ply = submit(c, write_mesh_to_memory(sphere, MeshFormat::kPly).value(), "discretize.target_tets=3000", {},
                    "application/x-ply");
  ASSERT_TRUE(ply);
  EXPECT_EQ(ply->status, 202) << ply->body;
  EXPECT_EQ(body_json(ply).value("input_name", ""), "upload.ply");
  // STL has no labels: one part, on purpose.
  auto stl = submit(c, write_mesh_to_memory(sphere, MeshFormat::kStl).value(),
                    "discretize.target_tets=3000&validate.allow_single_label=true", {}, "application/octet-stream");
  ASSERT_TRUE(stl);
  EXPECT_EQ(stl->status, 202) << stl->body;
  EXPECT_EQ(body_json(stl).value("input_name", ""), "upload.stl");
  EXPECT_EQ(body_json(stl).value("input_faces", ""), std::to_string(sphere.mesh.num_faces()));
  // multipart/form-data: the file part names format and input, the options part is JSON.
  httplib::MultipartFormDataItems form = {
      {"mesh", write_mesh_to_memory(sphere, MeshFormat::k3mf).value(), "sphere.3mf", "application/octet-stream"},
      {"options", R"({"discretize":{"target_tets":3000},"seed":9})", "", "application/json"},
  };
  auto mp = c.Post("/v1/jobs?client_label=form", form);
  ASSERT_TRUE(mp);
  EXPECT_EQ(mp->status, 202) << mp->body;
  const json job = body_json(mp);
  EXPECT_EQ(job.value("input_name", ""), "sphere.3mf");
  EXPECT_EQ(job.value("client_label", ""), "form");
  EXPECT_EQ(job["options"].value("seed", ""), "9");
  EXPECT_EQ(job["options"]["discretize"].value("target_tets", ""), "3000");
  expect_problem(c.Post("/v1/jobs", httplib::MultipartFormDataItems{{"file", "x", "x.stl", "model/stl"}}), 400,
                 "BAD_REQUEST", "'mesh'");
  EXPECT_TRUE(wait_state(c, job.value("id", ""), "SUCCEEDED")) << server.log();
}

TEST(RestE2E, EveryErrorIsProblemJson) {
  const fs::path dir = test::temp_dir();
  RestServer server({"--workers", "1", "--max-upload-mb", "1", "--max-faces", "3000"}, dir);
  auto c = server.client();
  const std::string mesh = sphere_drc(3);  // 1,280 faces

  expect_problem(c.Get("/v1/jobs/j-nope"), 404, "JOB_NOT_FOUND", "j-nope");
  expect_problem(c.Post("/v1/jobs/j-nope:cancel", "", "text/plain"), 404, "JOB_NOT_FOUND");
  expect_problem(c.Get("/v1/jobs/j-nope/events"), 404, "JOB_NOT_FOUND");
  expect_problem(c.Get("/v1/jobs/j-nope/report"), 404, "JOB_NOT_FOUND");
  expect_problem(c.Get("/v1/nothing"), 404, "NO_SUCH_ROUTE", "/v1/nothing");

  // Bad meshes: the validation message says what and where.
  AttributedMesh open = fixtures::sphere_with_cap(25, 3);
  open.mesh.triangles.resize(open.mesh.triangles.size() - 3);
  open.mesh.face_labels.resize(open.mesh.triangles.size());
  auto open_ply = write_mesh_to_memory(open, MeshFormat::kPly);
  ASSERT_TRUE(open_ply.ok()) << open_ply.error().to_string();
  expect_problem(submit(c, open_ply.value(), "", {}, "application/x-ply"), 400, "OPEN_BOUNDARY", "edge");
  std::string corrupt = mesh;
  for (size_t i = 16; i < corrupt.size(); i += 5) corrupt[i] = static_cast<char>(corrupt[i] ^ 0x33);
  expect_problem(submit(c, corrupt), 400, "PARSE_ERROR");
  expect_problem(submit(c, ""), 400, "BAD_REQUEST", "no mesh");
  // Sizes.
  expect_problem(submit(c, std::string(1536 * 1024, 'x'), "", {}, "application/octet-stream"), 413, "UPLOAD_TOO_LARGE",
                 "--max-upload-mb 1");
  expect_problem(submit(c, sphere_drc(4)), 413, "TOO_LARGE", "5120");
  expect_problem(submit(c, mesh, "discretize.target_tets=9000000"), 400, "INVALID_OPTION", "--max-tets");
  // Formats and options.
  expect_problem(submit(c, mesh, "", {}, "text/html"), 415, "UNSUPPORTED_MEDIA_TYPE", "text/html");
  expect_problem(submit(c, mesh, "input_format=gltf"), 415, "UNSUPPORTED_MEDIA_TYPE", "gltf");
  expect_problem(submit(c, "hello, no mesh here", "", {}, "application/octet-stream"), 415, "UNSUPPORTED_MEDIA_TYPE");
  expect_problem(submit(c, mesh, "discretize.target_tetz=5"), 400, "BAD_REQUEST", "target_tetz");
  expect_problem(submit(c, mesh, "discretize.target_tets=many"), 400, "BAD_REQUEST", "many");
  expect_problem(submit(c, mesh, "discretize.target_tets=0"), 400, "INVALID_OPTION", "target_tets");
  expect_problem(submit(c, mesh, "discretize.radius_edge_ratio=1.0"), 400, "INVALID_OPTION", "radius_edge_ratio");
  expect_problem(submit(c, mesh, "partition.proposal=magic"), 400, "BAD_REQUEST", "magic");
  expect_problem(submit(c, mesh, "options=%7Bnot-json"), 400, "BAD_REQUEST", "options");
  expect_problem(c.Get("/v1/jobs?page_token=zzz"), 400, "BAD_REQUEST", "zzz");
  expect_problem(c.Get("/v1/jobs?state=DONE"), 400, "BAD_REQUEST", "DONE");

  // A job that exists: parts out of range, a format the route does not serve.
  auto ok = submit(c, mesh, "discretize.target_tets=3000");
  ASSERT_TRUE(ok && ok->status == 202) << (ok ? ok->body : "");
  const std::string id = body_json(ok).value("id", "");
  ASSERT_TRUE(wait_state(c, id, "SUCCEEDED")) << server.log();
  expect_problem(c.Get(("/v1/jobs/" + id + "/parts/99").c_str()), 404, "PART_NOT_FOUND", "no part '99'");
  expect_problem(c.Get(("/v1/jobs/" + id + "/parts/x").c_str()), 404, "PART_NOT_FOUND");
  expect_problem(c.Get(("/v1/jobs/" + id + "/parts/0?format=obj").c_str()), 400, "BAD_REQUEST", "obj");

  // The server kept serving, and counted each refusal by its code.
  const std::string m = metrics_text(c);
  EXPECT_EQ(metric(m, "volseg_requests_rejected_total{api=\"http\",reason=\"OPEN_BOUNDARY\"}"), 1);
  EXPECT_EQ(metric(m, "volseg_requests_rejected_total{api=\"http\",reason=\"UPLOAD_TOO_LARGE\"}"), 1);
  EXPECT_EQ(metric(m, "volseg_requests_rejected_total{api=\"http\",reason=\"UNSUPPORTED_MEDIA_TYPE\"}"), 3);
  EXPECT_EQ(metric(m, "volseg_jobs_accepted_total{api=\"http\"}"), 1);
}

TEST(RestE2E, CancelFullQueueStreamLimitAndShutdown) {
  const fs::path dir = test::temp_dir();
  RestServer server({"--workers", "1", "--queue-size", "1", "--http-threads", "4"}, dir);
  auto c = server.client();
  // A: long enough to be cancelled while it runs; B waits behind it; C finds the queue full.
  auto a = submit(c, sphere_drc(4), "discretize.target_tets=400000");
  ASSERT_TRUE(a && a->status == 202) << (a ? a->body : "");
  const std::string a_id = body_json(a).value("id", "");
  ASSERT_TRUE(wait_state(c, a_id, "RUNNING")) << server.log();
  auto b = submit(c, sphere_drc(3));
  ASSERT_TRUE(b && b->status == 202) << (b ? b->body : "");
  const std::string b_id = body_json(b).value("id", "");
  std::string m = metrics_text(c);  // while A runs and B waits
  EXPECT_EQ(metric(m, "volseg_jobs{state=\"running\"}"), 1) << m;
  EXPECT_EQ(metric(m, "volseg_queue_depth"), 1) << m;
  EXPECT_EQ(metric(m, "volseg_workers_busy"), 1) << m;
  EXPECT_EQ(metric(m, "volseg_worker_utilization"), 1) << m;
  auto full = submit(c, sphere_drc(3));
  expect_problem(full, 503, "QUEUE_FULL");
  EXPECT_FALSE(full->get_header_value("Retry-After").empty());
  expect_problem(c.Get(("/v1/jobs/" + b_id + "/report").c_str()), 409, "JOB_NOT_READY", "QUEUED");
  expect_problem(c.Get(("/v1/jobs/" + b_id + "/parts/0").c_str()), 409, "JOB_NOT_READY");

  // Two event streams on B fill --http-threads 4 minus 2; a third is refused. Then
  // their clients go away: the server's streams end (no thread stays behind).
  std::atomic<bool> quit{false};
  std::atomic<int> opened{0};
  std::vector<std::thread> watchers;
  for (int i = 0; i < 2; ++i)
    watchers.emplace_back([&] {
      auto wc = server.client();
      read_events(wc, b_id, {}, [&](const std::vector<SseEvent>& ev) {
        if (ev.size() == 1) opened++;
        return quit.load();
      });
    });
  for (int i = 0; i < 100 && opened < 2; ++i) std::this_thread::sleep_for(50ms);
  ASSERT_EQ(opened.load(), 2) << server.log();
  EXPECT_EQ(metric(metrics_text(c), "volseg_open_streams{api=\"http\"}"), 2);
  expect_problem(c.Get(("/v1/jobs/" + b_id + "/events").c_str()), 503, "TOO_MANY_STREAMS");
  quit = true;  // the receivers return false at the next heartbeat (2 s): the clients disconnect
  for (auto& t : watchers) t.join();
  double open_streams = -1;
  for (int i = 0; i < 100; ++i) {
    open_streams = metric(metrics_text(c), "volseg_open_streams{api=\"http\"}");
    if (open_streams == 0) break;
    std::this_thread::sleep_for(100ms);
  }
  EXPECT_EQ(open_streams, 0) << server.log();

  // Cancel: QUEUED B at once; RUNNING A within seconds, its stream ending CANCELLED.
  auto cb = c.Post(("/v1/jobs/" + b_id + ":cancel").c_str(), "", "text/plain");
  ASSERT_TRUE(cb && cb->status == 200) << (cb ? cb->body : "") << server.log();
  EXPECT_EQ(body_json(cb).value("state", ""), "CANCELLED") << cb->body;
  auto ca = c.Post(("/v1/jobs/" + a_id + ":cancel").c_str(), "", "text/plain");
  // A must still be running here (about 4 s in); its state says if it finished first.
  ASSERT_TRUE(ca && ca->status == 200) << (ca ? ca->body : "") << server.log();
  EXPECT_TRUE(body_json(ca).value("cancel_requested", false)) << ca->body;
  const auto t0 = std::chrono::steady_clock::now();
  const auto events = read_events(c, a_id);
  ASSERT_FALSE(events.empty());
  EXPECT_EQ(events.back().data.value("state", ""), "CANCELLED") << events.back().data.dump();
  EXPECT_EQ(events.back().data["error"].value("code", ""), "CANCELLED") << events.back().data.dump();
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 10);
  expect_problem(c.Get(("/v1/jobs/" + a_id + "/report").c_str()), 409, "JOB_NOT_READY", "CANCELLED");
  m = metrics_text(c);
  EXPECT_EQ(metric(m, "volseg_jobs{state=\"cancelled\"}"), 2) << m;
  EXPECT_EQ(metric(m, "volseg_jobs_finished_total{outcome=\"cancelled\"}"), 1) << m;
  EXPECT_EQ(metric(m, "volseg_requests_rejected_total{api=\"http\",reason=\"QUEUE_FULL\"}"), 1) << m;
  EXPECT_EQ(metric(m, "volseg_queue_capacity"), 1) << m;

  // Shutdown with a job running: not ready, no new jobs, the watcher gets the final event.
  auto d = submit(c, sphere_drc(4), "discretize.target_tets=60000");
  ASSERT_TRUE(d && d->status == 202);
  const std::string d_id = body_json(d).value("id", "");
  ASSERT_TRUE(wait_state(c, d_id, "RUNNING")) << server.log();
  std::vector<SseEvent> d_events;
  std::thread watcher([&] {
    auto wc = server.client();
    d_events = read_events(wc, d_id);
  });
  std::this_thread::sleep_for(200ms);
  server.process().signal(SIGTERM);
  bool saw_not_ready = false;
  for (int i = 0; i < 100 && !saw_not_ready; ++i) {
    auto r = c.Get("/readyz");
    if (r && r->status == 503) {
      saw_not_ready = true;
      expect_problem(r, 503, "SHUTTING_DOWN");
      expect_problem(submit(c, sphere_drc(3)), 503, "SHUTTING_DOWN");
    }
    std::this_thread::sleep_for(20ms);
  }
  // D (60k tets) must outlive SIGTERM + 200 ms for /readyz to say 503.
  EXPECT_TRUE(saw_not_ready) << server.log();
  watcher.join();
  ASSERT_FALSE(d_events.empty()) << server.log();
  EXPECT_EQ(d_events.back().data.value("state", ""), "SUCCEEDED") << d_events.back().data.dump();
  EXPECT_EQ(server.process().wait(30), 0) << server.log();
}

TEST(RestE2E, AuthAndTlsAsForGrpc) {
  const fs::path dir = test::temp_dir();
  const std::string gen = "openssl req -x509 -newkey rsa:2048 -nodes -days 2 -subj /CN=localhost "
                          "-addext subjectAltName=IP:127.0.0.1,DNS:localhost -keyout " +
                          (dir / "key.pem").string() + " -out " + (dir / "cert.pem").string() + " >/dev/null 2>&1";
  if (std::system(gen.c_str()) != 0) GTEST_SKIP() << "no openssl command to make a certificate";
  std::ofstream(dir / "token") << "s3cret-token\n";
  RestServer server({"--workers", "1", "--auth-token-file", (dir / "token").string(), "--tls-cert",
                     (dir / "cert.pem").string(), "--tls-key", (dir / "key.pem").string()},
                    dir);
  httplib::SSLClient c("127.0.0.1", server.port());
  c.set_ca_cert_path((dir / "cert.pem").c_str());
  c.enable_server_certificate_verification(true);
  c.set_read_timeout(60, 0);

  auto none = c.Get("/v1/jobs");
  expect_problem(none, 401, "UNAUTHENTICATED", "Authorization");
  EXPECT_EQ(none->get_header_value("WWW-Authenticate"), "Bearer realm=\"volseg\"");
  expect_problem(c.Get("/v1/jobs", {{"Authorization", "Bearer wrong"}}), 401, "UNAUTHENTICATED", "not valid");
  expect_problem(c.Get("/v1/jobs", {{"Authorization", "Basic czNjcmV0"}}), 401, "UNAUTHENTICATED");
  const httplib::Headers h = {{"Authorization", "Bearer s3cret-token"}};
  auto list = c.Get("/v1/jobs", h);
  ASSERT_TRUE(list);
  EXPECT_EQ(list->status, 200) << list->body;
  // Probes and the scrape stay open, as gRPC health does.
  for (const char* open : {"/healthz", "/readyz", "/metrics"}) {
    auto r = c.Get(open);
    ASSERT_TRUE(r) << open;
    EXPECT_EQ(r->status, 200) << open;
  }
  // A job with the token: submitted, watched and fetched over HTTPS.
  const std::string mesh = sphere_drc(3);
  expect_problem(submit(c, mesh), 401, "UNAUTHENTICATED");
  auto r = submit(c, mesh, "discretize.target_tets=3000", h);
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 202) << r->body;
  const std::string id = body_json(r).value("id", "");
  expect_problem(c.Get(("/v1/jobs/" + id + "/events").c_str()), 401, "UNAUTHENTICATED");
  const auto events = read_events(c, id, h);
  ASSERT_FALSE(events.empty());
  EXPECT_EQ(events.back().data.value("state", ""), "SUCCEEDED");
  expect_problem(c.Get(("/v1/jobs/" + id + "/parts/0?format=stl").c_str()), 401, "UNAUTHENTICATED");
  auto part = c.Get(("/v1/jobs/" + id + "/parts/0?format=stl").c_str(), h);
  ASSERT_TRUE(part && part->status == 200);
  expect_solid(part->body, MeshFormat::kStl);
  EXPECT_EQ(metric(metrics_text(c), "volseg_requests_rejected_total{api=\"http\",reason=\"UNAUTHENTICATED\"}"), 6);
  // Plain HTTP to the HTTPS port gets no answer.
  httplib::Client plain("127.0.0.1", server.port());
  plain.set_read_timeout(5, 0);
  auto p = plain.Get("/healthz");
  EXPECT_TRUE(!p || p->status != 200);
}

}  // namespace
}  // namespace volseg
