// The service in-process: error mapping, the in-memory job store, and a real
// VolsegServer on 127.0.0.1 (port 0) driven through the generated stubs.
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cmath>
#include <future>
#include <limits>
#include <set>
#include <thread>

#include "convert.h"
#include "errors.h"
#include "grpc_health.h"
#include "memory_job_store.h"
#include "part_checksum.h"
#include "server.h"
#include "test_support.h"
#include "volseg/fixtures.h"
#include "volseg/io.h"
#include "volseg/pipeline.h"

namespace volseg::server {
namespace {

using namespace std::chrono_literals;
using Steady = std::chrono::steady_clock;

double seconds_since(Steady::time_point t) {
  return std::chrono::duration<double>(Steady::now() - t).count();
}

// ---- error mapping --------------------------------------------------------------

TEST(ErrorMapping, EveryCoreCodeMapsByItsKind) {
  for (int c = static_cast<int>(ErrorCode::kIoError); c <= static_cast<int>(ErrorCode::kInternal); ++c) {
    const auto code = static_cast<ErrorCode>(c);
    grpc::Status s = to_grpc_status({code, "where"});
    grpc::StatusCode want = grpc::StatusCode::INTERNAL;
    if (is_input_error(code)) want = grpc::StatusCode::INVALID_ARGUMENT;
    if (code == ErrorCode::kCancelled) want = grpc::StatusCode::CANCELLED;
    if (code == ErrorCode::kDeadlineExceeded) want = grpc::StatusCode::DEADLINE_EXCEEDED;
    if (code == ErrorCode::kTetrahedralizationFailed || code == ErrorCode::kPartitionFailed)
      want = grpc::StatusCode::FAILED_PRECONDITION;
    EXPECT_EQ(s.error_code(), want) << error_code_name(code);
    EXPECT_EQ(s.error_message(), std::string(error_code_name(code)) + ": where");
  }
  EXPECT_TRUE(to_grpc_status({ErrorCode::kOk, ""}).ok());
}

TEST(ErrorMapping, ServiceCodes) {
  auto code = [](ServiceCode c) { return to_grpc_status(service_error(c, "m")).error_code(); };
  EXPECT_EQ(code(ServiceCode::kNotFound), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(code(ServiceCode::kEvicted), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(code(ServiceCode::kQueueFull), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_EQ(code(ServiceCode::kStreamLimit), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_EQ(code(ServiceCode::kUploadTooLarge), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(code(ServiceCode::kBadRequest), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(code(ServiceCode::kAlreadyExists), grpc::StatusCode::ALREADY_EXISTS);
  EXPECT_EQ(code(ServiceCode::kNotReady), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_EQ(code(ServiceCode::kUnauthenticated), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(code(ServiceCode::kShuttingDown), grpc::StatusCode::UNAVAILABLE);
  EXPECT_EQ(code(ServiceCode::kClientGone), grpc::StatusCode::CANCELLED);
}

// ---- conversion -------------------------------------------------------------------

TEST(Convert, OptionsMirrorTheCliAndUnsetMeansCoreDefault) {
  v1::SegmentOptions o;
  auto d = to_core(o);
  ASSERT_TRUE(d.ok());
  const SegmentOptions def;
  EXPECT_EQ(d->options.discretize.target_tets, def.discretize.target_tets);
  EXPECT_EQ(d->options.discretize.radius_edge_ratio, def.discretize.radius_edge_ratio);
  EXPECT_EQ(d->options.seed, def.seed);
  EXPECT_EQ(d->options.partition.method, def.partition.method);
  EXPECT_EQ(d->options.partition.interface, def.partition.interface);
  EXPECT_EQ(d->part_format, MeshFormat::kStl);
  EXPECT_EQ(d->options.smoothing, def.smoothing);
  EXPECT_EQ(d->options.smooth.method, def.smooth.method);
  EXPECT_EQ(d->options.smooth.min_thickness_mm, def.smooth.min_thickness_mm);
  EXPECT_EQ(d->options.extraction, def.extraction);
  EXPECT_EQ(d->options.extract.max_splits, def.extract.max_splits);
  EXPECT_EQ(d->options.partition.min_thickness_mm, def.partition.min_thickness_mm);
  EXPECT_EQ(d->options.extract.collapse_min_edge_mm, def.extract.collapse_min_edge_mm);
  EXPECT_EQ(d->options.extract.collapse_flips, def.extract.collapse_flips);
  EXPECT_EQ(d->options.extract.trim, def.extract.trim);

  o.mutable_validate()->set_max_labels(7);
  o.mutable_discretize()->set_target_tets(12345);
  o.mutable_discretize()->set_max_edge_mm(1.5);
  o.mutable_discretize()->set_radius_edge_ratio(2.5);
  o.mutable_partition()->set_proposal(v1::PROPOSAL_RBF);
  o.mutable_partition()->set_rbf_max_points(99);
  o.mutable_partition()->set_interface(v1::INTERFACE_LEVEL_SET);
  o.set_seed(42);
  o.set_verify(false);
  o.set_part_format(v1::PART_FORMAT_3MF);
  o.mutable_smoothing()->set_method(v1::SMOOTHING_FAIRING);
  o.mutable_smoothing()->set_min_thickness_mm(2.5);
  o.mutable_extraction()->set_enabled(false);
  o.mutable_extraction()->set_max_splits(3);
  o.mutable_partition()->set_thin_walls(false);
  o.mutable_extraction()->set_min_edge_mm(0.01);
  o.mutable_extraction()->set_flips(false);
  o.mutable_extraction()->set_trim(!ExtractOptions{}.trim);
  o.set_clearance_mm(0.25);
  auto c = to_core(o);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->options.validate.max_labels, 7u);
  EXPECT_EQ(c->options.discretize.target_tets, 12345u);
  EXPECT_EQ(c->options.discretize.max_edge_mm, 1.5);
  EXPECT_EQ(c->options.discretize.radius_edge_ratio, 2.5);
  EXPECT_EQ(c->options.partition.method, ProposalMethod::kRbf);
  EXPECT_EQ(c->options.partition.rbf_max_control_points, 99u);
  EXPECT_EQ(c->options.partition.interface, InterfaceMethod::kLevelSet);
  EXPECT_EQ(c->options.seed, 42u);
  EXPECT_FALSE(c->options.verify);
  EXPECT_EQ(c->part_format, MeshFormat::k3mf);
  EXPECT_TRUE(c->options.smoothing);
  EXPECT_EQ(c->options.smooth.method, SmoothMethod::kFairing);
  EXPECT_EQ(c->options.smooth.min_thickness_mm, 2.5);
  EXPECT_FALSE(c->options.extraction);
  EXPECT_EQ(c->options.extract.max_splits, 3);
  EXPECT_EQ(c->options.partition.min_thickness_mm, 0.0);  // the thickness step off
  EXPECT_EQ(c->options.extract.collapse_min_edge_mm, 0.01);
  EXPECT_EQ(c->options.extract.collapse_min_edge_rel, def.extract.collapse_min_edge_rel);
  EXPECT_FALSE(c->options.extract.collapse_flips);
  EXPECT_EQ(c->options.extract.trim, !ExtractOptions{}.trim);
  EXPECT_EQ(c->options.clearance.clearance_mm, 0.25);
  // On again: a positive value, which segment() replaces by the minimum thickness.
  o.mutable_partition()->set_thin_walls(true);
  EXPECT_GT(to_core(o)->options.partition.min_thickness_mm, 0.0);
  // 0 turns the whole collapse step off, as the CLI's --min-edge 0.
  o.mutable_extraction()->set_min_edge_mm(0);
  auto off = to_core(o);
  ASSERT_TRUE(off.ok());
  EXPECT_EQ(off->options.extract.collapse_min_edge_rel, 0.0);
  EXPECT_EQ(off->options.extract.collapse_min_angle_deg, 0.0);
  o.mutable_smoothing()->set_method(v1::SMOOTHING_NONE);
  EXPECT_FALSE(to_core(o)->options.smoothing);

  v1::SegmentOptions bad;
  bad.mutable_discretize()->set_max_edge_mm(-1);
  auto e = to_core(bad);
  ASSERT_FALSE(e.ok());
  EXPECT_EQ(to_grpc_status(e.error()).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(e.error().message.find("max_edge_mm"), std::string::npos);
  bad.Clear();
  bad.set_clearance_mm(-0.1);
  auto neg = to_core(bad);
  ASSERT_FALSE(neg.ok());
  EXPECT_NE(neg.error().message.find("clearance_mm"), std::string::npos);
  bad.Clear();
  bad.mutable_discretize()->set_target_tets(0);
  EXPECT_FALSE(to_core(bad).ok());
  bad.Clear();
  bad.mutable_smoothing()->set_min_thickness_mm(-0.5);
  auto t = to_core(bad);
  ASSERT_FALSE(t.ok());
  EXPECT_NE(t.error().message.find("min_thickness_mm"), std::string::npos);
  bad.Clear();
  bad.mutable_smoothing()->set_method(static_cast<v1::SmoothingMethod>(77));
  EXPECT_FALSE(to_core(bad).ok());
  bad.Clear();
  bad.mutable_extraction()->set_max_splits(1'000'000);
  EXPECT_FALSE(to_core(bad).ok());
  for (const double edge : {-1e-3, std::numeric_limits<double>::quiet_NaN()}) {
    bad.Clear();
    bad.mutable_extraction()->set_min_edge_mm(edge);
    auto me = to_core(bad);
    ASSERT_FALSE(me.ok()) << edge;
    EXPECT_NE(me.error().message.find("extraction.min_edge_mm"), std::string::npos) << me.error().message;
  }
}

TEST(Convert, UnknownEnumValuesAreInvalidArgumentNamingTheField) {
  v1::SegmentOptions o;
  o.mutable_partition()->set_interface(static_cast<v1::InterfaceMethod>(7));
  auto e = to_core(o);
  ASSERT_FALSE(e.ok());
  EXPECT_EQ(to_grpc_status(e.error()).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(e.error().message.find("partition.interface 7"), std::string::npos) << e.error().message;
}

TEST(Convert, RadiusEdgeRatioOutOfRangeIsInvalidArgumentNamingTheField) {
  for (const double bad : {1.0, std::numeric_limits<double>::quiet_NaN(), 1000.0,
                           std::numeric_limits<double>::infinity()}) {
    v1::SegmentOptions o;
    o.mutable_discretize()->set_radius_edge_ratio(bad);
    auto e = to_core(o);
    ASSERT_FALSE(e.ok()) << bad;
    EXPECT_EQ(to_grpc_status(e.error()).error_code(), grpc::StatusCode::INVALID_ARGUMENT) << bad;
    EXPECT_NE(e.error().message.find("discretize.radius_edge_ratio"), std::string::npos) << e.error().message;
    EXPECT_NE(e.error().message.find(std::to_string(bad)), std::string::npos) << e.error().message;
  }
  // The bounds themselves are accepted.
  for (const double ok : {1.1, 100.0}) {
    v1::SegmentOptions o;
    o.mutable_discretize()->set_radius_edge_ratio(ok);
    auto c = to_core(o);
    ASSERT_TRUE(c.ok()) << ok;
    EXPECT_EQ(c->options.discretize.radius_edge_ratio, ok);
  }
}

// ---- the in-memory store -----------------------------------------------------------

JobSpec spec_with(std::string key = "", std::string options_wire = "") {
  JobSpec s;
  s.idempotency_key = std::move(key);
  s.options_wire = std::move(options_wire);
  s.input = std::make_shared<const AttributedMesh>(fixtures::sphere_with_cap(25, 1));
  return s;
}

std::shared_ptr<const JobResult> result_of_bytes(size_t n) {
  auto r = std::make_shared<JobResult>();
  PartData p;
  p.draco.assign(n, 'x');
  r->parts.push_back(std::move(p));
  return r;
}

TEST(JobStore, BoundedQueueInOrder) {
  InMemoryJobStore store({.queue_size = 2});
  auto a = store.submit(spec_with());
  auto b = store.submit(spec_with());
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->queue_position, 0u);
  EXPECT_EQ(b->queue_position, 1u);
  auto c = store.submit(spec_with());
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(to_grpc_status(c.error()).error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(c.error().message.find("--queue-size"), std::string::npos);
  auto claimed = store.claim();
  ASSERT_TRUE(claimed);
  EXPECT_EQ(claimed->id, a->id);
  EXPECT_TRUE(claimed->spec.input);
  EXPECT_EQ(store.get(b->id)->queue_position, 0u);
  EXPECT_TRUE(store.submit(spec_with()).ok());  // a slot is free again
}

TEST(JobStore, IdempotencyKey) {
  InMemoryJobStore store({});
  auto a = store.submit(spec_with("k1", "opts"));
  auto again = store.submit(spec_with("k1", "opts"));
  ASSERT_TRUE(a.ok() && again.ok());
  EXPECT_EQ(a->id, again->id);
  EXPECT_EQ(store.stats().queued, 1u);
  auto other = store.submit(spec_with("k1", "other options"));
  ASSERT_FALSE(other.ok());
  EXPECT_EQ(to_grpc_status(other.error()).error_code(), grpc::StatusCode::ALREADY_EXISTS);
  auto found = store.find_by_key("k1", "opts");
  ASSERT_TRUE(found.ok() && found->has_value());
  EXPECT_EQ((*found)->id, a->id);
  EXPECT_FALSE(store.find_by_key("k2", "opts")->has_value());
}

TEST(JobStore, EveryJobEndsInAFinalState) {
  InMemoryJobStore store({});
  auto queued = store.submit(spec_with());
  auto ok = store.submit(spec_with());
  auto bad = store.submit(spec_with());
  auto cancelled = store.cancel(queued->id);
  ASSERT_TRUE(cancelled.ok());
  EXPECT_EQ(cancelled->state, JobState::kCancelled);
  ASSERT_TRUE(cancelled->error);
  EXPECT_EQ(cancelled->error->code_name(), "CANCELLED");
  EXPECT_FALSE(store.get(queued->id)->spec.input);  // the upload is released

  auto j1 = store.claim();
  ASSERT_EQ(j1->id, ok->id);
  store.finish(j1->id, {result_of_bytes(10), std::nullopt});
  auto j2 = store.claim();
  ASSERT_EQ(j2->id, bad->id);
  store.finish(j2->id, {nullptr, Error{ErrorCode::kOpenBoundary, "3 boundary edges"}});
  EXPECT_EQ(store.get(ok->id)->state, JobState::kSucceeded);
  auto f = store.get(bad->id);
  EXPECT_EQ(f->state, JobState::kFailed);
  EXPECT_EQ(f->error->code_name(), "OPEN_BOUNDARY");
  EXPECT_EQ(f->error->message, "3 boundary edges");
  // Transitions are all recorded, oldest first.
  ASSERT_EQ(f->transitions.size(), 3u);
  EXPECT_EQ(f->transitions[0].state, JobState::kQueued);
  EXPECT_EQ(f->transitions[1].state, JobState::kRunning);
  EXPECT_EQ(f->transitions[2].state, JobState::kFailed);
  // Cancelling a final job changes nothing.
  EXPECT_EQ(store.cancel(ok->id)->state, JobState::kSucceeded);
}

TEST(JobStore, CancelRunningReachesTheContext) {
  InMemoryJobStore store({});
  auto a = store.submit(spec_with());
  auto job = store.claim();
  ASSERT_FALSE(job->context->cancelled());
  auto c = store.cancel(a->id);
  EXPECT_EQ(c->state, JobState::kRunning);
  EXPECT_TRUE(c->cancel_requested);
  EXPECT_TRUE(job->context->cancelled());
  store.finish(a->id, {nullptr, job->context->check().error()});
  auto done = store.get(a->id);
  EXPECT_EQ(done->state, JobState::kCancelled);
  EXPECT_NE(done->error->message.find("CancelJob"), std::string::npos);
}

TEST(JobStore, EvictionByTimeLeavesAClearNotFound) {
  InMemoryJobStore store({.retention_s = 10});
  auto a = store.submit(spec_with("key"));
  store.finish(store.claim()->id, {result_of_bytes(100), std::nullopt});
  store.evict(Clock::now() + 5s);
  EXPECT_TRUE(store.get(a->id).ok());
  store.evict(Clock::now() + 11s);
  auto g = store.get(a->id);
  ASSERT_FALSE(g.ok());
  EXPECT_EQ(to_grpc_status(g.error()).error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_NE(g.error().message.find("evicted"), std::string::npos);
  EXPECT_NE(g.error().message.find("--retention-s"), std::string::npos);
  auto unknown = store.get("j-nope");
  ASSERT_FALSE(unknown.ok());
  EXPECT_EQ(unknown.error().message.find("evicted"), std::string::npos);
  // The key is free again.
  auto b = store.submit(spec_with("key"));
  EXPECT_NE(b->id, a->id);
  EXPECT_EQ(store.stats().evicted, 1u);
}

TEST(JobStore, EvictionBySizeOldestFirstNewestStays) {
  InMemoryJobStore store({.retention_bytes = 2800});
  std::vector<std::string> ids;
  for (int i = 0; i < 4; ++i) {
    ids.push_back(store.submit(spec_with())->id);
    store.finish(store.claim()->id, {result_of_bytes(1000), std::nullopt});
    std::this_thread::sleep_for(2ms);  // distinct end times
  }
  // Each result costs a bit more than 1000 bytes (not 1400): two fit, the two oldest go.
  EXPECT_FALSE(store.get(ids[0]).ok());
  EXPECT_FALSE(store.get(ids[1]).ok());
  EXPECT_TRUE(store.get(ids[2]).ok());
  EXPECT_TRUE(store.get(ids[3]).ok());
  EXPECT_NE(store.get(ids[0]).error().message.find("--retention-mb"), std::string::npos);
  EXPECT_LE(store.stats().retained_bytes, 2800u);

  InMemoryJobStore tiny({.retention_bytes = 10});
  auto big = tiny.submit(spec_with());
  tiny.finish(tiny.claim()->id, {result_of_bytes(1000), std::nullopt});
  EXPECT_TRUE(tiny.get(big->id).ok());  // the newest result is kept even over budget
}

TEST(JobStore, ListPagesAndFilters) {
  InMemoryJobStore store({.queue_size = 100});
  std::vector<std::string> ids;
  for (int i = 0; i < 7; ++i) ids.push_back(store.submit(spec_with())->id);
  ASSERT_TRUE(store.cancel(ids[1]).ok());
  ASSERT_TRUE(store.cancel(ids[4]).ok());
  std::vector<std::string> seen;
  ListQuery q;
  q.page_size = 3;
  for (;;) {
    ListPage p = store.list(q);
    for (const auto& j : p.jobs) seen.push_back(j.id);
    EXPECT_LE(p.jobs.size(), 3u);
    if (!p.next_after_seq) break;
    q.after_seq = p.next_after_seq;
  }
  EXPECT_EQ(seen, ids);
  q = {};
  q.states = {JobState::kCancelled};
  ListPage c = store.list(q);
  ASSERT_EQ(c.jobs.size(), 2u);
  EXPECT_EQ(c.jobs[0].id, ids[1]);
  EXPECT_EQ(c.jobs[1].id, ids[4]);
}

TEST(JobStore, SubscribersSeeChangesAndUnsubscribeWaits) {
  InMemoryJobStore store({});
  auto a = store.submit(spec_with());
  std::atomic<int> calls{0};
  std::atomic<bool> inside{false};
  uint64_t token = store.subscribe(a->id, [&] {
    inside = true;
    std::this_thread::sleep_for(50ms);
    calls++;
    inside = false;
  });
  ASSERT_NE(token, 0u);
  EXPECT_EQ(store.subscribe("j-unknown", [] {}), 0u);
  std::thread t([&] { store.claim(); });
  while (!inside) std::this_thread::yield();
  store.unsubscribe(token);  // returns only after the running callback
  EXPECT_FALSE(inside);
  t.join();
  const int after = calls;
  store.progress(a->id, "validate", 1);
  EXPECT_EQ(calls, after);
}

// ---- a real server in this process -------------------------------------------------

std::string draco_of(const AttributedMesh& m) {
  auto bytes = write_mesh_to_memory(m, MeshFormat::kDraco);
  EXPECT_TRUE(bytes.ok());
  return bytes.ok() ? bytes.value() : std::string();
}

// The small job of most tests: ~1,300 faces, a few thousand tets, well under a second.
const std::string& small_draco() {
  static const std::string d = draco_of(fixtures::sphere_with_cap(25, 3));
  return d;
}
// A job that runs for several seconds (about 300k tets) unless cancelled.
const std::string& long_draco() {
  static const std::string d = draco_of(fixtures::sphere_with_cap(25, 4));
  return d;
}

v1::SegmentOptions small_options() {
  v1::SegmentOptions o;
  o.mutable_discretize()->set_target_tets(3000);
  return o;
}
v1::SegmentOptions long_options() {
  v1::SegmentOptions o;
  o.mutable_discretize()->set_target_tets(300000);
  return o;
}

class Harness {
 public:
  explicit Harness(ServerConfig cfg = {}) {
    cfg.listen = "127.0.0.1:0";
    auto s = VolsegServer::start(std::move(cfg));
    EXPECT_TRUE(s.ok()) << (s.ok() ? "" : s.error().to_string());
    if (!s.ok()) return;
    server = std::move(s.value());
    channel = grpc::CreateChannel(server->address(), grpc::InsecureChannelCredentials());
    stub = v1::Segmentation::NewStub(channel);
  }

  void auth(grpc::ClientContext& ctx) const {
    if (!token.empty()) ctx.AddMetadata("authorization", "Bearer " + token);
  }

  grpc::Status submit(std::string_view draco, const v1::SegmentOptions& o, v1::Job* job,
                      const std::string& key = "", size_t chunk = size_t{1} << 20,
                      v1::InputFormat format = v1::INPUT_FORMAT_DRACO) {
    grpc::ClientContext ctx;
    auth(ctx);
    auto w = stub->SubmitJob(&ctx, job);
    v1::SubmitJobRequest r;
    r.mutable_header()->set_input_format(format);
    *r.mutable_header()->mutable_options() = o;
    r.mutable_header()->set_idempotency_key(key);
    r.mutable_header()->set_input_name("test.drc");
    bool ok = w->Write(r);
    for (size_t off = 0; ok && off < draco.size(); off += chunk) {
      r.Clear();
      r.set_chunk(std::string(draco.substr(off, chunk)));
      ok = w->Write(r);
    }
    if (ok) w->WritesDone();
    return w->Finish();
  }

  grpc::Status get(const std::string& id, v1::Job* job) {
    grpc::ClientContext ctx;
    auth(ctx);
    v1::GetJobRequest r;
    r.set_job_id(id);
    return stub->GetJob(&ctx, r, job);
  }

  v1::Job cancel(const std::string& id) {
    grpc::ClientContext ctx;
    auth(ctx);
    v1::CancelJobRequest r;
    r.set_job_id(id);
    v1::Job j;
    EXPECT_TRUE(stub->CancelJob(&ctx, r, &j).ok());
    return j;
  }

  // Polls until the predicate holds or the timeout passes.
  v1::Job wait_until(const std::string& id, const std::function<bool(const v1::Job&)>& pred,
                     double timeout_s) {
    const auto start = Steady::now();
    v1::Job j;
    while (seconds_since(start) < timeout_s) {
      j.Clear();
      if (get(id, &j).ok() && pred(j)) return j;
      std::this_thread::sleep_for(5ms);
    }
    ADD_FAILURE() << "job " << id << " still " << v1::JobState_Name(j.state()) << " after " << timeout_s << " s";
    return j;
  }
  v1::Job wait_final(const std::string& id, double timeout_s = 120) {
    return wait_until(id, [](const v1::Job& j) {
      return j.state() == v1::SUCCEEDED || j.state() == v1::FAILED || j.state() == v1::CANCELLED;
    }, timeout_s);
  }

  grpc::Status fetch(const std::string& id, std::vector<v1::PartChunk>* chunks, uint32_t part = 0,
                     uint64_t offset = 0, uint32_t max_chunk = 0) {
    grpc::ClientContext ctx;
    auth(ctx);
    v1::FetchPartsRequest r;
    r.set_job_id(id);
    r.set_start_part(part);
    r.set_start_offset(offset);
    r.set_max_chunk_bytes(max_chunk);
    auto reader = stub->FetchParts(&ctx, r);
    v1::PartChunk c;
    while (reader->Read(&c)) chunks->push_back(c);
    return reader->Finish();
  }

  // Every part's bytes, reassembled from the chunks.
  std::vector<std::string> parts(const std::string& id) {
    std::vector<v1::PartChunk> chunks;
    EXPECT_TRUE(fetch(id, &chunks).ok());
    std::vector<std::string> out;
    for (const auto& c : chunks) {
      if (c.part_index() >= out.size()) out.resize(c.part_index() + 1);
      EXPECT_EQ(c.offset(), out[c.part_index()].size());
      out[c.part_index()] += c.data();
    }
    return out;
  }

  size_t job_count() {
    grpc::ClientContext ctx;
    auth(ctx);
    v1::ListJobsRequest r;
    r.set_page_size(500);
    v1::ListJobsResponse resp;
    EXPECT_TRUE(stub->ListJobs(&ctx, r, &resp).ok());
    return static_cast<size_t>(resp.jobs_size());
  }

  std::unique_ptr<VolsegServer> server;
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<v1::Segmentation::Stub> stub;
  std::string token;
};

ServerConfig config(unsigned workers, size_t queue = 16) {
  ServerConfig c;
  c.workers = workers;
  c.store.queue_size = queue;
  return c;
}

using test::health_status;

// grpc.reflection.v1alpha list_services through a generic bidi stream.
std::string reflection_services(const std::shared_ptr<grpc::Channel>& channel) {
  grpc::GenericStub stub(channel);
  grpc::CompletionQueue cq;
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + 10s);
  auto call = stub.PrepareCall(&ctx, "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo", &cq);
  void* tag;
  bool ok;
  auto step = [&](intptr_t t) { return cq.Next(&tag, &ok) && tag == reinterpret_cast<void*>(t) && ok; };
  call->StartCall(reinterpret_cast<void*>(1));
  if (!step(1)) return "";
  const std::string req = std::string("\x3a\x01*", 3);  // field 7 list_services = "*"
  grpc::Slice slice(req);
  grpc::ByteBuffer request(&slice, 1), response;
  call->Write(request, reinterpret_cast<void*>(2));
  if (!step(2)) return "";
  call->Read(&response, reinterpret_cast<void*>(3));
  if (!step(3)) return "";
  std::vector<grpc::Slice> slices;
  (void)response.Dump(&slices);
  std::string bytes;
  for (const auto& sl : slices) bytes.append(reinterpret_cast<const char*>(sl.begin()), sl.size());
  call->WritesDone(reinterpret_cast<void*>(4));
  step(4);
  grpc::Status st;
  call->Finish(&st, reinterpret_cast<void*>(5));
  step(5);
  return bytes;
}

TEST(Service, ReflectionListsTheService) {
  Harness h(config(1));
  const std::string listed = reflection_services(h.channel);
  EXPECT_NE(listed.find("volseg.v1.Segmentation"), std::string::npos);
  EXPECT_NE(listed.find("grpc.health.v1.Health"), std::string::npos);
}

TEST(Service, HealthIsServing) {
  Harness h(config(1));
  EXPECT_EQ(health_status(h.channel), 1);  // SERVING
  EXPECT_EQ(health_status(h.channel, "volseg.v1.Segmentation"), 1);
}

TEST(Service, SubmitWatchFetchMatchesTheLocalPipeline) {
  Harness h(config(2));
  v1::Job job;
  ASSERT_TRUE(h.submit(small_draco(), small_options(), &job).ok());
  EXPECT_FALSE(job.id().empty());
  EXPECT_TRUE(job.state() == v1::QUEUED || job.state() == v1::RUNNING);
  EXPECT_EQ(job.input_faces(), 1280u);
  EXPECT_EQ(job.input_bytes(), small_draco().size());

  // WatchJob: the current state first, progress in [0, 1], the final event with the report.
  grpc::ClientContext ctx;
  v1::WatchJobRequest wr;
  wr.set_job_id(job.id());
  auto reader = h.stub->WatchJob(&ctx, wr);
  std::vector<v1::JobEvent> events;
  v1::JobEvent ev;
  while (reader->Read(&ev)) events.push_back(ev);
  ASSERT_TRUE(reader->Finish().ok());
  ASSERT_GE(events.size(), 2u);
  std::set<std::string> stages;
  for (const auto& e : events) {
    EXPECT_GE(e.progress(), 0);
    EXPECT_LE(e.progress(), 1);
    if (e.state() == v1::RUNNING) stages.insert(e.stage());
  }
  EXPECT_TRUE(stages.count("partition")) << "progress events should name the pipeline stages";
  const v1::JobEvent& last = events.back();
  ASSERT_EQ(last.state(), v1::SUCCEEDED);
  ASSERT_TRUE(last.has_result());
  EXPECT_TRUE(last.result().verified());

  // The same job run locally on the same decoded input, same options.
  auto input = read_mesh_from_memory(small_draco(), MeshFormat::kDraco);
  ASSERT_TRUE(input.ok());
  auto core = to_core(small_options());
  Context local_ctx;
  auto local = segment(input.value(), core->options, local_ctx);
  ASSERT_TRUE(local.ok());
  const v1::JobResult& r = last.result();
  ASSERT_EQ(static_cast<size_t>(r.parts_size()), local->parts.parts.size());
  EXPECT_EQ(r.tets(), local->tets);

  std::vector<std::string> parts = h.parts(job.id());
  ASSERT_EQ(parts.size(), local->parts.parts.size());
  for (size_t i = 0; i < parts.size(); ++i) {
    const v1::PartInfo& info = r.parts(static_cast<int>(i));
    const Part& lp = local->parts.parts[i];
    EXPECT_EQ(info.draco_bytes(), parts[i].size());
    EXPECT_EQ(std::string(proto::as_bytes(proto::sha256(parts[i]))), info.sha256());
    EXPECT_EQ(info.faces(), lp.mesh.num_faces());
    EXPECT_EQ(info.label(), lp.label);
    EXPECT_NEAR(info.volume_mm3(), lp.volume_mm3, 1e-9 * std::abs(lp.volume_mm3));
    auto decoded = read_mesh_from_memory(parts[i], MeshFormat::kDraco);
    ASSERT_TRUE(decoded.ok());
    EXPECT_EQ(decoded->mesh.num_faces(), lp.mesh.num_faces());
    // float32 positions: the volume agrees to float32 rounding.
    EXPECT_NEAR(signed_volume(decoded->mesh), lp.volume_mm3, 1e-5 * std::abs(lp.volume_mm3));
    EXPECT_TRUE(test::topology(decoded->mesh).closed_manifold_oriented());
  }
  // The report is report.json's document with the part file names.
  EXPECT_NE(r.report_json().find("\"file\": \"" + r.parts(0).file_name() + "\""), std::string::npos);
  EXPECT_NE(r.report_json().find("\"test.drc\""), std::string::npos);
}

TEST(Service, FetchResumesFromPartAndOffset) {
  Harness h(config(1));
  v1::Job job;
  ASSERT_TRUE(h.submit(small_draco(), small_options(), &job).ok());
  ASSERT_EQ(h.wait_final(job.id()).state(), v1::SUCCEEDED);
  std::vector<std::string> whole = h.parts(job.id());
  ASSERT_GE(whole.size(), 2u);

  // Small chunks: every chunk ≤ the asked size, sha256 and part size in each.
  std::vector<v1::PartChunk> chunks;
  ASSERT_TRUE(h.fetch(job.id(), &chunks, 0, 0, 1000).ok());
  size_t lasts = 0;
  for (const auto& c : chunks) {
    EXPECT_LE(c.data().size(), 1000u);
    EXPECT_EQ(c.part_bytes(), whole[c.part_index()].size());
    EXPECT_EQ(c.sha256().size(), 32u);
    lasts += c.last();
  }
  EXPECT_EQ(lasts, whole.size());

  // Resume in the middle of part 1.
  const uint64_t off = whole[1].size() / 2;
  chunks.clear();
  ASSERT_TRUE(h.fetch(job.id(), &chunks, 1, off).ok());
  ASSERT_FALSE(chunks.empty());
  EXPECT_EQ(chunks[0].part_index(), 1u);
  EXPECT_EQ(chunks[0].offset(), off);
  std::string tail;
  for (const auto& c : chunks)
    if (c.part_index() == 1) tail += c.data();
  EXPECT_EQ(tail, whole[1].substr(off));

  chunks.clear();
  grpc::Status past = h.fetch(job.id(), &chunks, 1, whole[1].size() + 1);
  EXPECT_EQ(past.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  past = h.fetch(job.id(), &chunks, 99, 0);
  EXPECT_EQ(past.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
}

TEST(Service, BadUploadsGetTheirStatusAndTheServerKeepsServing) {
  ServerConfig c = config(1);
  c.limits.admission.max_upload_bytes = 256 * 1024;
  c.limits.admission.max_faces = 50'000;
  Harness h(std::move(c));
  v1::Job job;

  // Corrupt Draco: right magic, garbage after it.
  std::string corrupt = small_draco();
  for (size_t i = 16; i < corrupt.size(); i += 7) corrupt[i] = static_cast<char>(corrupt[i] ^ 0x5a);
  grpc::Status s = h.submit(corrupt, small_options(), &job);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("PARSE_ERROR"), std::string::npos) << s.error_message();
  s = h.submit("not a draco file at all", small_options(), &job);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("Draco"), std::string::npos) << s.error_message();

  // A mesh with a hole: the validation message.
  AttributedMesh open = fixtures::sphere_with_cap(25, 3);
  open.mesh.triangles.pop_back();
  open.mesh.face_labels.pop_back();
  s = h.submit(draco_of(open), small_options(), &job);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("OPEN_BOUNDARY"), std::string::npos) << s.error_message();

  // Over --max-upload-mb: refused during the upload.
  std::string big = "DRACO" + std::string(300 * 1024, '\x01');
  s = h.submit(big, small_options(), &job, "", 64 * 1024);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("--max-upload-mb"), std::string::npos) << s.error_message();

  // Over --max-faces.
  s = h.submit(draco_of(fixtures::sphere_with_cap(25, 6)), small_options(), &job);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("TOO_LARGE"), std::string::npos) << s.error_message();

  // Over --max-tets.
  v1::SegmentOptions huge = small_options();
  huge.mutable_discretize()->set_target_tets(uint64_t{1} << 40);
  s = h.submit(small_draco(), huge, &job);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("--max-tets"), std::string::npos) << s.error_message();

  EXPECT_EQ(h.job_count(), 0u);  // none of them became a job
  ASSERT_TRUE(h.submit(small_draco(), small_options(), &job).ok());
  EXPECT_EQ(h.wait_final(job.id()).state(), v1::SUCCEEDED);
}

TEST(Service, LosslessPlyUploadsSegmentTheExactInput) {
  Harness h(config(1));
  const AttributedMesh mesh = fixtures::sphere_with_cap(25, 3);
  auto ply = write_mesh_to_memory(mesh, MeshFormat::kPly);
  ASSERT_TRUE(ply.ok());
  v1::Job job;
  ASSERT_TRUE(h.submit(ply.value(), small_options(), &job, "", size_t{1} << 20, v1::INPUT_FORMAT_PLY).ok());
  v1::Job done = h.wait_final(job.id());
  ASSERT_EQ(done.state(), v1::SUCCEEDED);
  // Double positions arrive unchanged: the result is the core's on the very mesh.
  Context ctx;
  auto local = segment(mesh, to_core(small_options())->options, ctx);
  ASSERT_TRUE(local.ok());
  EXPECT_EQ(done.result().tets(), local->tets);
  ASSERT_EQ(static_cast<size_t>(done.result().parts_size()), local->parts.parts.size());
  for (size_t i = 0; i < local->parts.parts.size(); ++i)
    EXPECT_EQ(done.result().parts(static_cast<int>(i)).volume_mm3(), local->parts.parts[i].volume_mm3);

  std::string broken = ply.value().substr(0, ply->size() / 2);
  grpc::Status s = h.submit(broken, small_options(), &job, "", size_t{1} << 20, v1::INPUT_FORMAT_PLY);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("PARSE_ERROR"), std::string::npos) << s.error_message();
  s = h.submit(ply.value(), small_options(), &job, "", size_t{1} << 20, static_cast<v1::InputFormat>(7));
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("input_format"), std::string::npos) << s.error_message();
}

TEST(Service, MalformedStreamsAreRefused) {
  Harness h(config(1));
  v1::Job job;
  {  // a chunk first
    grpc::ClientContext ctx;
    auto w = h.stub->SubmitJob(&ctx, &job);
    v1::SubmitJobRequest r;
    r.set_chunk("DRACO");
    w->Write(r);
    w->WritesDone();
    grpc::Status s = w->Finish();
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(s.error_message().find("header"), std::string::npos);
  }
  {  // a chunk over 1 MiB
    grpc::Status s = h.submit(std::string((1 << 20) + 1, 'x'), small_options(), &job, "", (1 << 20) + 1);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(s.error_message().find("1 MiB"), std::string::npos);
  }
  {  // a header announcing more bytes than sent
    grpc::ClientContext ctx;
    auto w = h.stub->SubmitJob(&ctx, &job);
    v1::SubmitJobRequest r;
    r.mutable_header()->set_total_bytes(small_draco().size() + 10);
    w->Write(r);
    r.Clear();
    r.set_chunk(small_draco());
    w->Write(r);
    w->WritesDone();
    grpc::Status s = w->Finish();
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(s.error_message().find("announced"), std::string::npos);
  }
  EXPECT_EQ(h.job_count(), 0u);
}

TEST(Service, IdempotencyKeyReturnsTheSameJob) {
  Harness h(config(1));
  v1::Job a, b, c;
  ASSERT_TRUE(h.submit(small_draco(), small_options(), &a, "order-17").ok());
  ASSERT_TRUE(h.submit(small_draco(), small_options(), &b, "order-17").ok());
  EXPECT_EQ(a.id(), b.id());
  EXPECT_EQ(h.job_count(), 1u);
  v1::SegmentOptions other = small_options();
  other.set_seed(99);
  grpc::Status s = h.submit(small_draco(), other, &c, "order-17");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::ALREADY_EXISTS);
  EXPECT_EQ(h.wait_final(a.id()).state(), v1::SUCCEEDED);
}

TEST(Service, UnknownJobIsNotFoundAndFetchBeforeSuccessIsRefused) {
  Harness h(config(1));
  v1::Job j;
  grpc::Status s = h.get("j-000999-deadbeef", &j);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_NE(s.error_message().find("j-000999-deadbeef"), std::string::npos);
  std::vector<v1::PartChunk> chunks;
  EXPECT_EQ(h.fetch("j-nope", &chunks).error_code(), grpc::StatusCode::NOT_FOUND);

  v1::Job job;
  ASSERT_TRUE(h.submit(long_draco(), long_options(), &job).ok());
  s = h.fetch(job.id(), &chunks);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_NE(s.error_message().find("SUCCEEDED"), std::string::npos);
  h.cancel(job.id());
  EXPECT_EQ(h.wait_final(job.id(), 5).state(), v1::CANCELLED);
}

TEST(Service, FullQueueIsResourceExhausted) {
  Harness h(config(1, 1));
  v1::Job running, queued, refused;
  ASSERT_TRUE(h.submit(long_draco(), long_options(), &running).ok());
  h.wait_until(running.id(), [](const v1::Job& j) { return j.state() == v1::RUNNING; }, 10);
  ASSERT_TRUE(h.submit(small_draco(), small_options(), &queued).ok());
  EXPECT_EQ(queued.state(), v1::QUEUED);
  EXPECT_EQ(queued.queue_position(), 0u);
  grpc::Status s = h.submit(small_draco(), small_options(), &refused);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(s.error_message().find("--queue-size"), std::string::npos);
  // Cancelling the queued job is immediate and frees the slot.
  EXPECT_EQ(h.cancel(queued.id()).state(), v1::CANCELLED);
  ASSERT_TRUE(h.submit(small_draco(), small_options(), &queued).ok());
  h.cancel(running.id());
  EXPECT_EQ(h.wait_final(running.id(), 5).state(), v1::CANCELLED);
  EXPECT_EQ(h.wait_final(queued.id()).state(), v1::SUCCEEDED);
}

// Cancel in different stages of a long job: TetGen (a killed child process)
// and the partition (the core's own loops).
class CancelRunning : public ::testing::TestWithParam<const char*> {};

TEST_P(CancelRunning, EndsWithinOneSecondAndFreesTheWorker) {
  Harness h(config(1));
  v1::Job job;
  ASSERT_TRUE(h.submit(long_draco(), long_options(), &job).ok());
  const std::string stage = GetParam();
  h.wait_until(job.id(), [&](const v1::Job& j) {
    return (j.state() == v1::RUNNING && j.stage() == stage) ||
           (j.state() != v1::RUNNING && j.state() != v1::QUEUED);
  }, 60);
  v1::Job before;
  ASSERT_TRUE(h.get(job.id(), &before).ok());
  ASSERT_EQ(before.state(), v1::RUNNING) << "the job ended before the cancel";
  RecordProperty("stage_at_cancel", before.stage());
  const auto start = Steady::now();
  v1::Job c = h.cancel(job.id());
  EXPECT_TRUE(c.cancel_requested());
  v1::Job done = h.wait_final(job.id(), 5);
  const double took = seconds_since(start);
  EXPECT_EQ(done.state(), v1::CANCELLED);
  EXPECT_LT(took, 1.0) << "cancelled in stage " << before.stage();
  EXPECT_EQ(done.error().code(), "CANCELLED");
  EXPECT_NE(done.error().message().find("CancelJob"), std::string::npos);
  // The worker is free: the next job starts at once and succeeds.
  v1::Job next;
  ASSERT_TRUE(h.submit(small_draco(), small_options(), &next).ok());
  h.wait_until(next.id(), [](const v1::Job& j) { return j.state() != v1::QUEUED; }, 1.0);
  EXPECT_EQ(h.wait_final(next.id()).state(), v1::SUCCEEDED);
  EXPECT_EQ(h.server->store().stats().running, 0u);
}

INSTANTIATE_TEST_SUITE_P(InStage, CancelRunning, ::testing::Values("tetrahedralize", "partition", "smooth"),
                         [](const auto& p) { return std::string(p.param); });

TEST(Service, DroppedClientDuringUploadLeavesNoJob) {
  Harness h(config(1));
  v1::Job job;
  {
    grpc::ClientContext ctx;
    auto w = h.stub->SubmitJob(&ctx, &job);
    v1::SubmitJobRequest r;
    *r.mutable_header()->mutable_options() = small_options();
    ASSERT_TRUE(w->Write(r));
    r.Clear();
    r.set_chunk(small_draco().substr(0, 1000));
    ASSERT_TRUE(w->Write(r));
    ctx.TryCancel();  // the client goes away mid-upload
    EXPECT_EQ(w->Finish().error_code(), grpc::StatusCode::CANCELLED);
  }
  std::this_thread::sleep_for(200ms);
  EXPECT_EQ(h.job_count(), 0u);
  StoreStats st = h.server->store().stats();
  EXPECT_EQ(st.queued + st.running, 0u);
  EXPECT_EQ(h.server->service().open_streams(), 0u);
}

TEST(Service, ExpiredDeadlineDuringUploadLeavesNoJob) {
  Harness h(config(1));
  v1::Job job;
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + 300ms);
  auto w = h.stub->SubmitJob(&ctx, &job);
  v1::SubmitJobRequest r;
  *r.mutable_header()->mutable_options() = small_options();
  w->Write(r);
  r.Clear();
  r.set_chunk(small_draco().substr(0, 100));
  w->Write(r);
  std::this_thread::sleep_for(600ms);  // a stalled upload
  r.set_chunk(small_draco().substr(100));
  w->Write(r);
  w->WritesDone();
  EXPECT_EQ(w->Finish().error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  std::this_thread::sleep_for(200ms);
  EXPECT_EQ(h.job_count(), 0u);
  EXPECT_EQ(h.server->store().stats().running, 0u);
}

TEST(Service, WatchDeadlineEndsTheStreamNotTheJob) {
  Harness h(config(1));
  v1::Job job;
  ASSERT_TRUE(h.submit(small_draco(), small_options(), &job).ok());
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + 1ms);
  v1::WatchJobRequest wr;
  wr.set_job_id(job.id());
  auto reader = h.stub->WatchJob(&ctx, wr);
  v1::JobEvent ev;
  while (reader->Read(&ev)) {
  }
  const grpc::Status s = reader->Finish();
  const v1::Job done = h.wait_final(job.id());
  EXPECT_EQ(done.state(), v1::SUCCEEDED);
  if (s.ok()) GTEST_SKIP() << "the job ended before the 1 ms deadline";
  EXPECT_EQ(s.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  EXPECT_EQ(h.server->service().open_streams(), 0u);
}

TEST(Service, EvictedJobAnswersNotFoundSayingSo) {
  ServerConfig c = config(1);
  c.store.retention_s = 0.3;
  Harness h(std::move(c));
  v1::Job job;
  ASSERT_TRUE(h.submit(small_draco(), small_options(), &job).ok());
  ASSERT_EQ(h.wait_final(job.id()).state(), v1::SUCCEEDED);
  std::this_thread::sleep_for(800ms);
  v1::Job j;
  grpc::Status s = h.get(job.id(), &j);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_NE(s.error_message().find("evicted"), std::string::npos) << s.error_message();
}

TEST(Service, StreamLimitIsResourceExhausted) {
  ServerConfig c = config(1);
  c.limits.max_streams = 1;
  Harness h(std::move(c));
  v1::Job job;
  ASSERT_TRUE(h.submit(long_draco(), long_options(), &job).ok());
  grpc::ClientContext first;
  v1::WatchJobRequest wr;
  wr.set_job_id(job.id());
  auto open = h.stub->WatchJob(&first, wr);
  v1::JobEvent ev;
  ASSERT_TRUE(open->Read(&ev));  // the slot is taken
  grpc::ClientContext second;
  auto refused = h.stub->WatchJob(&second, wr);
  while (refused->Read(&ev)) {
  }
  grpc::Status s = refused->Finish();
  EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(s.error_message().find("--max-streams"), std::string::npos);
  v1::Job tmp;
  EXPECT_EQ(h.submit(small_draco(), small_options(), &tmp).error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  // Unary calls are not streams.
  EXPECT_TRUE(h.get(job.id(), &tmp).ok());
  first.TryCancel();
  while (open->Read(&ev)) {
  }
  (void)open->Finish();
  h.cancel(job.id());
  EXPECT_EQ(h.wait_final(job.id(), 5).state(), v1::CANCELLED);
}

TEST(Service, TokenIsRequiredWhenAuthIsOn) {
  ServerConfig c = config(1);
  c.auth_token = "s3cret-token";
  Harness h(std::move(c));
  v1::Job job;
  grpc::Status s = h.submit(small_draco(), small_options(), &job);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_NE(s.error_message().find("authorization"), std::string::npos);
  h.token = "wrong";
  s = h.get("j-1", &job);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_NE(s.error_message().find("not valid"), std::string::npos);
  h.token = "s3cret-token-and-more";
  EXPECT_EQ(h.get("j-1", &job).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(health_status(h.channel), 1);  // probes need no token
  h.token = "s3cret-token";
  ASSERT_TRUE(h.submit(small_draco(), small_options(), &job).ok());
  EXPECT_EQ(h.wait_final(job.id()).state(), v1::SUCCEEDED);
}

TEST(Service, ShutdownFinishModeFinishesRunningAndCancelsQueued) {
  Harness h(config(1));
  v1::Job running, queued;
  ASSERT_TRUE(h.submit(small_draco(), small_options(), &running).ok());
  h.wait_until(running.id(), [](const v1::Job& j) { return j.state() == v1::RUNNING; }, 10);
  ASSERT_TRUE(h.submit(small_draco(), small_options(), &queued).ok());
  JobStore& store = h.server->store();
  h.server->shutdown();
  EXPECT_EQ(store.get(running.id())->state, JobState::kSucceeded);
  auto q = store.get(queued.id());
  EXPECT_EQ(q->state, JobState::kCancelled);
  EXPECT_NE(q->error->message.find("shutting down"), std::string::npos);
  EXPECT_EQ(health_status(h.channel), -static_cast<int>(grpc::StatusCode::UNAVAILABLE));
}

TEST(Service, ShutdownCancelModeStopsRunningJobsPromptly) {
  ServerConfig c = config(1);
  c.shutdown_mode = ShutdownMode::kCancel;
  Harness h(std::move(c));
  v1::Job running;
  ASSERT_TRUE(h.submit(long_draco(), long_options(), &running).ok());
  h.wait_until(running.id(), [](const v1::Job& j) { return j.state() == v1::RUNNING; }, 10);
  std::this_thread::sleep_for(500ms);
  const auto start = Steady::now();
  JobStore& store = h.server->store();
  h.server->shutdown();
  EXPECT_LT(seconds_since(start), 2.0);
  EXPECT_EQ(store.get(running.id())->state, JobState::kCancelled);
}

}  // namespace
}  // namespace volseg::server

// ---- robustness: the intake after stop, workers, requests during shutdown ------

namespace volseg::server {
namespace {

TEST(Executor, RefusesWorkAfterStopAndRunsWhatCameBefore) {
  std::atomic<int> ran{0};
  Executor e(2);
  for (int i = 0; i < 10; ++i) ASSERT_TRUE(e.post([&] { ran++; }));
  ASSERT_TRUE(e.post([] { throw 7; }));  // a throwing task ends no thread
  e.stop();
  EXPECT_EQ(ran.load(), 10);
  // Before, a task posted now was queued and never run: its caller waited forever.
  EXPECT_FALSE(e.post([&] { ran++; }));
  EXPECT_EQ(ran.load(), 10);
}

TEST(Service, WorkerCatchesEverythingAndFailsTheJobInternal) {
  ServerConfig c = config(1);
  std::atomic<int> calls{0};
  c.runner = [&calls](const JobSpec& spec, Context& ctx) -> JobOutcome {
    if (calls++ == 0) throw 42;  // not a std::exception: before, std::terminate ended the server
    return run_segmentation_job(spec, ctx);
  };
  Harness h(std::move(c));
  v1::Job first, second;
  ASSERT_TRUE(h.submit(small_draco(), small_options(), &first).ok());
  const v1::Job f = h.wait_final(first.id());
  EXPECT_EQ(f.state(), v1::FAILED);
  EXPECT_EQ(f.error().code(), "INTERNAL") << f.error().message();
  EXPECT_NE(f.error().message().find("unexpected exception"), std::string::npos) << f.error().message();
  // The same worker takes the next job.
  ASSERT_TRUE(h.submit(small_draco(), small_options(), &second).ok());
  EXPECT_EQ(h.wait_final(second.id()).state(), v1::SUCCEEDED);
}

// The delivery check fails the job, as it makes `volseg segment` exit 1. The
// same model far from the origin (1e8 mm: float32 keeps 8 mm there) is a
// valid input in double, but its parts lose faces once written as float32.
TEST(JobRunner, ABadDeliveredPartFailsTheJobNamingThePart) {
  auto run = [](const Vec3& offset) {
    AttributedMesh m = fixtures::sphere_with_cap(25, 3);
    for (Vec3& x : m.mesh.positions)
      for (int k = 0; k < 3; ++k) x[k] += offset[k];
    JobSpec spec;
    spec.input_name = "far.ply";
    spec.options.discretize.target_tets = 3000;
    spec.input = std::make_shared<const AttributedMesh>(std::move(m));
    Context ctx;
    return run_segmentation_job(spec, ctx);
  };
  const JobOutcome near = run({0, 0, 0});
  ASSERT_FALSE(near.error) << near.error->to_string();
  ASSERT_TRUE(near.result);
  EXPECT_NE(near.result->report_json.find("\"delivery\""), std::string::npos);
  const JobOutcome far = run({1e8, 0, 0});
  ASSERT_TRUE(far.error);
  EXPECT_FALSE(far.result);
  EXPECT_EQ(far.error->code, ErrorCode::kInternal);
  const std::string& msg = far.error->message;
  EXPECT_NE(msg.find("delivered part"), std::string::npos) << msg;
  EXPECT_NE(msg.find("part-0"), std::string::npos) << "names the part: " << msg;
  std::printf("[ message ] %s\n", msg.c_str());
}

// The same collar mesh through the job runner (Draco, float32): the job
// FAILED on the body's zero-area face; now it delivers clean parts.
TEST(JobRunner, CollarJobDeliversCleanParts) {
  JobSpec spec;
  spec.input_name = "collar.ply";
  spec.options.discretize = test::collar_steiner_on_edge();
  spec.input = std::make_shared<const AttributedMesh>(fixtures::dumbbell_with_collar());
  Context ctx;
  const JobOutcome out = run_segmentation_job(spec, ctx);
  ASSERT_FALSE(out.error) << out.error->to_string();
  ASSERT_TRUE(out.result);
  EXPECT_NE(out.result->report_json.find("\"delivery\""), std::string::npos);
}

// Through the service: the job ends FAILED with the delivery check's message.
TEST(Service, ABadDeliveredPartIsAFailedJob) {
  ServerConfig c = config(1);
  c.runner = [](const JobSpec& spec, Context& ctx) -> JobOutcome {
    JobSpec far = spec;  // the upload moved far from the origin, in double
    AttributedMesh m = *spec.input;
    for (Vec3& x : m.mesh.positions) x[0] += 1e8;
    far.input = std::make_shared<const AttributedMesh>(std::move(m));
    return run_segmentation_job(far, ctx);
  };
  Harness h(std::move(c));
  v1::Job job;
  ASSERT_TRUE(h.submit(small_draco(), small_options(), &job).ok());
  const v1::Job f = h.wait_final(job.id());
  EXPECT_EQ(f.state(), v1::FAILED);
  EXPECT_EQ(f.error().code(), "INTERNAL") << f.error().message();
  EXPECT_NE(f.error().message().find("delivered part"), std::string::npos) << f.error().message();
}

TEST(Service, RequestsDuringShutdownAllEnd) {
  // Submitters and readers keep going while the server shuts down: each call
  // ends (accepted, or refused with UNAVAILABLE / a closed channel), and
  // shutdown() returns. A hang shows as a future not ready after a minute.
  Harness h(config(1, 64));
  std::atomic<bool> stop{false};
  std::atomic<int> accepted{0}, refused{0};
  auto submitter = [&] {
    while (!stop) {
      v1::Job j;
      const grpc::Status st = h.submit(small_draco(), small_options(), &j, "", 4096);
      (st.ok() ? accepted : refused)++;
      if (!st.ok() && st.error_code() != grpc::StatusCode::UNAVAILABLE &&
          st.error_code() != grpc::StatusCode::CANCELLED && st.error_code() != grpc::StatusCode::RESOURCE_EXHAUSTED)
        ADD_FAILURE() << "submit during shutdown: " << st.error_code() << " " << st.error_message();
      v1::Job g;
      if (st.ok()) (void)h.get(j.id(), &g);
    }
  };
  std::vector<std::future<void>> clients;
  for (int i = 0; i < 4; ++i) clients.push_back(std::async(std::launch::async, submitter));
  while (accepted < 2) std::this_thread::sleep_for(10ms);
  auto down = std::async(std::launch::async, [&] { h.server->shutdown(); });
  ASSERT_EQ(down.wait_for(120s), std::future_status::ready) << "shutdown() hangs";
  std::this_thread::sleep_for(200ms);  // calls made after shutdown too
  stop = true;
  for (auto& f : clients) ASSERT_EQ(f.wait_for(60s), std::future_status::ready) << "a call hangs";
  EXPECT_GE(accepted.load(), 2);
  EXPECT_GT(refused.load(), 0);
  // Every accepted job ended in a final state.
  ListQuery q;
  q.page_size = 500;
  for (const auto& j : h.server->store().list(q).jobs) EXPECT_TRUE(is_final(j.state)) << j.id;
}

}  // namespace
}  // namespace volseg::server
