// The job API (server/src/job_api.h) called directly, as both transports call
// it, against both stores: in memory, and RedisJobStore on a redis-server
// process the test starts (tests/redis_process.h; skipped without one). Limits
// of the header and the upload, admission, idempotency keys, paging tokens
// (malformed ones too), cancel of queued and running jobs, the watch cursor,
// and fetching a result chunk by chunk. Workers are this test calling the
// store's worker side (claim, progress, finish).
#include <gtest/gtest.h>

#include <future>
#include <thread>

#include "job_api.h"
#include "redis_process.h"
#include "test_support.h"
#include "volseg/fixtures.h"
#include "volseg/io.h"

namespace volseg::server {
namespace {

using namespace std::chrono_literals;

using test::eventually;

// One redis-server for every test of the Redis store; each test its own key prefix.
test::RedisServer* shared_redis() {
  static std::unique_ptr<test::RedisServer> redis;
  if (!redis && test::have_redis_server())
    redis = std::make_unique<test::RedisServer>(std::filesystem::temp_directory_path() / "volseg-tests" /
                                                ("job_api_redis_" + std::to_string(getpid())));
  return redis.get();
}

class JobApiTest : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override { open({}); }
  void TearDown() override { close(); }

  void open(StoreOptions so, AdmissionLimits limits = {}) {
    close();
    std::string url;
    RedisStoreOptions ro;
    if (GetParam() == "redis") {
      test::RedisServer* redis = shared_redis();
      if (!redis) GTEST_SKIP() << "redis-server not installed (scripts/install-deps.sh installs it)";
      static int n = 0;
      url = redis->url();
      ro.prefix = "volseg-api-" + std::to_string(++n) + ":";
      ro.timeout_s = 1;
    }
    auto store = open_job_store(url, so, ro);
    ASSERT_TRUE(store.ok()) << store.error().to_string();
    store_ = std::move(store.value());
    intake_ = std::make_unique<Executor>(1);
    api_ = std::make_unique<JobApi>(*store_, *intake_, limits);
  }
  void close() {
    if (intake_) intake_->stop();
    api_.reset();
    intake_.reset();
    store_.reset();
  }

  static std::string ply_bytes() {
    auto bytes = write_mesh_to_memory(fixtures::sphere_with_cap(25, 2), MeshFormat::kPly);
    EXPECT_TRUE(bytes.ok());
    return bytes.value();
  }
  SubmitOptions options(uint32_t seed = 1) {
    v1::SegmentOptions o;
    o.mutable_discretize()->set_target_tets(3000);
    o.set_seed(seed);
    auto p = api_->prepare_options(o);
    EXPECT_TRUE(p.ok());
    return p.value();
  }
  Submission submission(SubmitHeader header = {}, uint32_t seed = 1) {
    return {{"test", "peer"}, std::move(header), options(seed), ply_bytes(), MeshFormat::kPly, nullptr, nullptr};
  }
  // JobApi::submit, waited for; `done` must run exactly once.
  Expected<JobSnapshot> submit(Submission s) {
    std::promise<Expected<JobSnapshot>> done;
    auto answer = done.get_future();
    std::atomic<int> calls{0};
    api_->submit(std::move(s), [&](Expected<JobSnapshot> r) {
      calls++;
      done.set_value(std::move(r));
    });
    auto r = answer.get();
    std::promise<void> drained;  // the intake thread is past the submit's task
    if (intake_->post([&] { drained.set_value(); })) drained.get_future().wait();
    EXPECT_EQ(calls.load(), 1);
    return r;
  }
  std::vector<std::string> all_ids() {
    std::vector<std::string> ids;
    ListRequest q;
    for (;;) {
      auto page = api_->list(q);
      EXPECT_TRUE(page.ok());
      if (!page.ok()) return ids;
      for (const auto& j : page->jobs) ids.push_back(j.id);
      if (page->next_page_token.empty()) return ids;
      q.page_token = page->next_page_token;
    }
  }
  static JobOutcome success() {
    auto r = std::make_shared<JobResult>();
    r->report_json = "{\"ok\":true}";
    for (uint32_t i = 0; i < 2; ++i) {
      PartData p;
      p.index = i;
      p.label = i + 1;
      p.file_name = "part-" + std::to_string(i) + ".stl";
      p.draco = std::string(2500 + 1000 * i, static_cast<char>('a' + i));
      r->parts.push_back(p);
    }
    JobOutcome o;
    o.result = r;
    return o;
  }

  std::unique_ptr<JobStore> store_;
  std::unique_ptr<Executor> intake_;
  std::unique_ptr<JobApi> api_;
};

std::string code_of(const ServiceError& e) { return e.code_name(); }

TEST_P(JobApiTest, HeaderLimitsNameTheFieldAndTheLimit) {
  EXPECT_FALSE(api_->check_header({std::string(128, 'k'), std::string(256, 'l'), std::string(1024, 'n')}));
  auto key = api_->check_header({std::string(129, 'k'), "", ""}, "Idempotency-Key");
  ASSERT_TRUE(key);
  EXPECT_EQ(code_of(*key), "BAD_REQUEST");
  EXPECT_EQ(key->message, "Idempotency-Key has 129 bytes, at most 128");
  auto label = api_->check_header({"", std::string(257, 'l'), ""});
  ASSERT_TRUE(label);
  EXPECT_EQ(label->message, "client_label has 257 bytes, at most 256");
  auto name = api_->check_header({"", "", std::string(1025, 'n')});
  ASSERT_TRUE(name);
  EXPECT_EQ(name->message, "input_name has 1025 bytes, at most 1024");
  const ServiceError big = api_->upload_too_large("the upload has 999 bytes or more");
  EXPECT_EQ(code_of(big), "UPLOAD_TOO_LARGE");
  EXPECT_EQ(big.message, "the upload has 999 bytes or more, over this server's limit of 268435456 bytes (--max-upload-mb 256)");
  v1::SegmentOptions bad;
  bad.mutable_discretize()->set_radius_edge_ratio(0.5);
  auto opts = api_->prepare_options(bad);
  ASSERT_FALSE(opts.ok());
  EXPECT_EQ(code_of(opts.error()), "INVALID_OPTION");
}

TEST_P(JobApiTest, SubmitAdmitsUnderTheLimitsAndRefusalsLeaveNoJob) {
  open({}, {.max_upload_bytes = 1 << 20, .max_faces = 100'000, .max_tets = 5000});
  auto ok = submit(submission({"", "label", "sphere.ply"}));
  ASSERT_TRUE(ok.ok()) << ok.error().message;
  EXPECT_EQ(ok->state, JobState::kQueued);
  EXPECT_EQ(ok->spec.client_label, "label");
  EXPECT_EQ(ok->spec.input_name, "sphere.ply");
  EXPECT_EQ(ok->spec.input_bytes, ply_bytes().size());
  EXPECT_EQ(ok->spec.input_faces, fixtures::sphere_with_cap(25, 2).mesh.num_faces());
  EXPECT_EQ(api_->get(ok->id)->id, ok->id);

  Submission corrupt = submission();
  corrupt.bytes.resize(corrupt.bytes.size() / 2);
  auto parse = submit(std::move(corrupt));
  ASSERT_FALSE(parse.ok());
  EXPECT_EQ(code_of(parse.error()), "PARSE_ERROR");

  Submission many_tets = submission();
  many_tets.options.core.options.discretize.target_tets = 6000;
  auto tets = submit(std::move(many_tets));
  ASSERT_FALSE(tets.ok());
  EXPECT_EQ(code_of(tets.error()), "INVALID_OPTION");
  EXPECT_NE(tets.error().message.find("--max-tets"), std::string::npos) << tets.error().message;

  Submission gone = submission();
  gone.client_gone = [] { return true; };
  auto left = submit(std::move(gone));
  ASSERT_FALSE(left.ok());
  EXPECT_EQ(code_of(left.error()), "CLIENT_GONE");

  Submission cancelled = submission();
  cancelled.context = std::make_shared<Context>();
  cancelled.context->cancel();
  auto stopped = submit(std::move(cancelled));
  ASSERT_FALSE(stopped.ok());
  EXPECT_EQ(code_of(stopped.error()), "CLIENT_GONE");

  EXPECT_EQ(all_ids(), std::vector<std::string>{ok->id});  // no refusal made a job

  open({}, {.max_upload_bytes = 1 << 20, .max_faces = 100, .max_tets = 5000});
  auto faces = submit(submission());
  ASSERT_FALSE(faces.ok());
  EXPECT_EQ(code_of(faces.error()), "TOO_LARGE");
}

TEST_P(JobApiTest, FullQueueAndStoppedIntakeAreRefused) {
  open({.queue_size = 2});
  ASSERT_TRUE(submit(submission()).ok());
  ASSERT_TRUE(submit(submission()).ok());
  auto full = submit(submission());
  ASSERT_FALSE(full.ok());
  EXPECT_EQ(code_of(full.error()), "QUEUE_FULL");
  intake_->stop();
  bool called = false;
  api_->submit(submission(), [&](Expected<JobSnapshot> r) {
    called = true;
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(code_of(r.error()), "SHUTTING_DOWN");
  });
  EXPECT_TRUE(called);  // answered at once: no task will ever run
}

TEST_P(JobApiTest, IdempotencyKeyAnswersTheSameJobAndRefusesOtherOptions) {
  const SubmitHeader header{"key-1", "", ""};
  EXPECT_FALSE(api_->resubmitted({"test", "peer"}, header, options())->has_value());
  auto first = submit(submission(header));
  ASSERT_TRUE(first.ok()) << first.error().message;
  auto again = api_->resubmitted({"test", "peer"}, header, options());
  ASSERT_TRUE(again.ok() && again->has_value());
  EXPECT_EQ((*again)->id, first->id);
  auto other = api_->resubmitted({"test", "peer"}, header, options(/*seed=*/2));
  ASSERT_FALSE(other.ok());
  EXPECT_EQ(code_of(other.error()), "IDEMPOTENCY_KEY_REUSED");
  // A second full submit with the key (two uploads racing): still the one job.
  auto twice = submit(submission(header));
  ASSERT_TRUE(twice.ok());
  EXPECT_EQ(twice->id, first->id);
  EXPECT_FALSE(api_->resubmitted({"test", "peer"}, {"", "", ""}, options())->has_value());  // no key: no lookup
  EXPECT_EQ(all_ids().size(), 1u);
}

TEST(PageToken, RoundTripsAndRefusesWhatThisServerDidNotIssue) {
  for (uint64_t seq : {uint64_t{1}, uint64_t{42}, uint64_t{1} << 40, uint64_t{9'999'999'999'999'999'999u}}) {
    auto back = parse_page_token(encode_page_token(seq));
    ASSERT_TRUE(back.ok()) << seq;
    EXPECT_EQ(*back, seq);
  }
  for (const char* bad : {"s", "s0", "x1", "S1", "1", "s-1", "s+1", "s 1", "s1 ", "s1x", "s0x10",
                          "s99999999999999999999", "s\n1", "ss1"}) {
    auto r = parse_page_token(bad);
    ASSERT_FALSE(r.ok()) << bad;
    EXPECT_EQ(code_of(r.error()), "BAD_REQUEST");
    EXPECT_EQ(r.error().message, "page_token '" + std::string(bad) + "' is not one this server issued");
  }
}

TEST_P(JobApiTest, ListPagesWithTokensFiltersByStateAndRefusesBadTokens) {
  std::vector<std::string> ids;
  for (int i = 0; i < 5; ++i) {
    auto s = submit(submission());
    ASSERT_TRUE(s.ok());
    ids.push_back(s->id);
  }
  std::vector<std::string> seen;
  ListRequest q;
  q.page_size = 2;
  std::vector<size_t> sizes;
  for (int guard = 0; guard < 10; ++guard) {
    auto page = api_->list(q);
    ASSERT_TRUE(page.ok());
    sizes.push_back(page->jobs.size());
    for (const auto& j : page->jobs) seen.push_back(j.id);
    if (page->next_page_token.empty()) break;
    EXPECT_EQ(page->next_page_token.front(), 's');
    q.page_token = page->next_page_token;
  }
  EXPECT_EQ(sizes, (std::vector<size_t>{2, 2, 1}));
  EXPECT_EQ(seen, ids);  // creation order, each once
  auto all = api_->list({});  // page_size 0: the default of 50
  ASSERT_TRUE(all.ok());
  EXPECT_EQ(all->jobs.size(), 5u);
  EXPECT_TRUE(all->next_page_token.empty());

  ASSERT_TRUE(api_->cancel({"test", "peer"}, ids[1]).ok());
  auto cancelled = api_->list({{JobState::kCancelled}, 0, ""});
  ASSERT_TRUE(cancelled.ok());
  ASSERT_EQ(cancelled->jobs.size(), 1u);
  EXPECT_EQ(cancelled->jobs[0].id, ids[1]);
  auto queued = api_->list({{JobState::kQueued, JobState::kRunning}, 0, ""});
  ASSERT_TRUE(queued.ok());
  EXPECT_EQ(queued->jobs.size(), 4u);

  for (const char* bad : {"s0", "garbage", "s-3", "s2x"}) {
    auto r = api_->list({{}, 2, bad});
    ASSERT_FALSE(r.ok()) << bad;
    EXPECT_EQ(code_of(r.error()), "BAD_REQUEST");
  }
  // A token past the end is a valid, empty last page.
  auto past = api_->list({{}, 2, encode_page_token(1'000'000)});
  ASSERT_TRUE(past.ok());
  EXPECT_TRUE(past->jobs.empty());
  EXPECT_TRUE(past->next_page_token.empty());
}

TEST_P(JobApiTest, CancelEndsQueuedJobsAndReachesRunningOnes) {
  auto queued = submit(submission());
  auto running = submit(submission());
  ASSERT_TRUE(queued.ok() && running.ok());
  auto claimed = store_->claim();  // the first in the queue
  ASSERT_TRUE(claimed);
  ASSERT_EQ(claimed->id, queued->id);
  auto c = api_->cancel({"test", "peer"}, running->id);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->state, JobState::kCancelled);
  auto r = api_->cancel({"test", "peer"}, claimed->id);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->state, JobState::kRunning);
  EXPECT_TRUE(r->cancel_requested);
  // In memory at once; through Redis by the worker's heartbeat (0.25 s).
  EXPECT_TRUE(eventually([&] { return claimed->context->cancelled(); }, 5));
  JobOutcome out;
  out.error = Error{ErrorCode::kCancelled, "cancelled"};
  store_->finish(claimed->id, out);
  EXPECT_TRUE(eventually([&] { return api_->get(claimed->id)->state == JobState::kCancelled; }, 5));
  auto missing = api_->cancel({"test", "peer"}, "no-such-job");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(code_of(missing.error()), "JOB_NOT_FOUND");
}

TEST_P(JobApiTest, WatchGivesTheCurrentStateThenEveryChangeAndEndsWithTheFinalOne) {
  auto job = submit(submission());
  ASSERT_TRUE(job.ok());
  // What a watcher relies on: after the last change, a callback that sees it
  // (the Redis store may fold several changes into one callback).
  std::atomic<bool> saw_final{false};
  const uint64_t token = api_->subscribe(job->id, [&] {
    if (auto s = api_->get(job->id); s.ok() && s->state == JobState::kSucceeded) saw_final = true;
  });
  ASSERT_NE(token, 0u);
  WatchCursor cursor(*job);
  auto first = cursor.next(*job);
  ASSERT_TRUE(first && first->transition);
  EXPECT_EQ(first->transition->state, JobState::kQueued);
  EXPECT_FALSE(cursor.next(*job));  // nothing new yet

  auto claimed = store_->claim();
  ASSERT_TRUE(claimed);
  store_->progress(job->id, "tetrahedralize", 0.5);
  store_->finish(job->id, success());
  ASSERT_TRUE(eventually([&] { return api_->get(job->id)->state == JobState::kSucceeded; }, 5));
  EXPECT_TRUE(eventually([&] { return saw_final.load(); }, 5));
  api_->unsubscribe(token);

  auto done = api_->get(job->id);
  ASSERT_TRUE(done.ok());
  std::vector<JobState> states;
  uint64_t last_id = first->id;
  while (auto ev = cursor.next(*done)) {
    EXPECT_GT(ev->id, last_id);  // event ids are versions: increasing
    last_id = ev->id;
    ASSERT_TRUE(ev->transition);  // every change is a state change here, the progress folded into RUNNING's
    states.push_back(ev->transition->state);
    if (cursor.final_sent()) break;
  }
  EXPECT_EQ(states, (std::vector<JobState>{JobState::kRunning, JobState::kSucceeded}));
  EXPECT_TRUE(cursor.final_sent());

  // A reconnect after the RUNNING event sees only SUCCEEDED; after the final one, nothing.
  WatchCursor resumed(*done);
  resumed.resume_after(done->transitions[1].version, *done);
  auto rest = resumed.next(*done);
  ASSERT_TRUE(rest && rest->transition);
  EXPECT_EQ(rest->transition->state, JobState::kSucceeded);
  WatchCursor over(*done);
  over.resume_after(done->transitions.back().version, *done);
  EXPECT_FALSE(over.next(*done));
  EXPECT_EQ(api_->subscribe("no-such-job", [] {}), 0u);
}

TEST_P(JobApiTest, WatchSeesProgressBetweenStateChanges) {
  auto job = submit(submission());
  ASSERT_TRUE(job.ok());
  ASSERT_TRUE(store_->claim());
  ASSERT_TRUE(eventually([&] { return api_->get(job->id)->state == JobState::kRunning; }, 5));
  auto running = api_->get(job->id);
  WatchCursor cursor(*running);
  auto ev = cursor.next(*running);
  ASSERT_TRUE(ev && ev->transition);
  EXPECT_EQ(ev->transition->state, JobState::kRunning);
  store_->progress(job->id, "partition", 0.25);
  ASSERT_TRUE(eventually([&] { return api_->get(job->id)->stage == "partition"; }, 5));
  auto moved = api_->get(job->id);
  auto progress = cursor.next(*moved);
  ASSERT_TRUE(progress);
  EXPECT_EQ(progress->transition, nullptr);  // a progress event: the snapshot's stage and fraction
  EXPECT_EQ(progress->id, moved->version);
  EXPECT_FALSE(cursor.next(*moved));
  EXPECT_FALSE(cursor.final_sent());
}

TEST_P(JobApiTest, FetchGivesEveryByteOnceFromAnyStartAndRefusesBadStarts) {
  auto job = submit(submission());
  ASSERT_TRUE(job.ok());
  auto early = api_->fetch({job->id});
  ASSERT_FALSE(early.ok());
  EXPECT_EQ(code_of(early.error()), "JOB_NOT_READY");
  EXPECT_NE(early.error().message.find("QUEUED"), std::string::npos);
  ASSERT_TRUE(store_->claim());
  const JobOutcome out = success();
  store_->finish(job->id, out);
  ASSERT_TRUE(eventually([&] { return api_->get(job->id)->state == JobState::kSucceeded; }, 5));

  // Reads from (part, offset) in chunks of at most `chunk`: the bytes of each part, in order.
  auto read = [&](uint64_t part, uint64_t offset, uint64_t chunk) {
    std::vector<std::string> got(out.result->parts.size());
    auto reader = api_->fetch({job->id, part, offset, chunk});
    EXPECT_TRUE(reader.ok()) << reader.error().message;
    if (!reader.ok()) return got;
    while (auto c = reader->next()) {
      EXPECT_LE(c->size, chunk ? chunk : kMaxChunkBytes);
      EXPECT_EQ(c->offset, got[c->part->index].size());
      got[c->part->index] += c->part->draco.substr(c->offset, c->size);
    }
    return got;
  };
  const auto& parts = out.result->parts;
  EXPECT_EQ(read(0, 0, 0), (std::vector<std::string>{parts[0].draco, parts[1].draco}));
  EXPECT_EQ(read(0, 0, 1000), (std::vector<std::string>{parts[0].draco, parts[1].draco}));
  EXPECT_EQ(read(0, 2500, 700), (std::vector<std::string>{"", parts[1].draco}));  // exactly at part 0's end
  auto resumed = api_->fetch({job->id, 1, 3000, 0});
  ASSERT_TRUE(resumed.ok());
  auto c = resumed->next();
  ASSERT_TRUE(c);
  EXPECT_EQ(c->offset, 3000u);
  EXPECT_EQ(c->size, parts[1].draco.size() - 3000);
  EXPECT_FALSE(resumed->next());
  EXPECT_FALSE(api_->fetch({job->id, 2, 0, 0})->next());  // at the very end: nothing left

  for (const FetchRequest& bad : {FetchRequest{job->id, 3, 0, 0}, FetchRequest{job->id, 2, 1, 0},
                                  FetchRequest{job->id, 0, 2501, 0}, FetchRequest{job->id, 0, 0, kMaxChunkBytes + 1}}) {
    auto r = api_->fetch(bad);
    ASSERT_FALSE(r.ok()) << bad.start_part << "/" << bad.start_offset << "/" << bad.max_chunk_bytes;
    EXPECT_EQ(code_of(r.error()), "BAD_REQUEST");
  }
  auto report = api_->succeeded(job->id);
  ASSERT_TRUE(report.ok());
  EXPECT_EQ(report->result->report_json, "{\"ok\":true}");
  auto unknown = api_->fetch({"no-such-job"});
  ASSERT_FALSE(unknown.ok());
  EXPECT_EQ(code_of(unknown.error()), "JOB_NOT_FOUND");
}

INSTANTIATE_TEST_SUITE_P(Store, JobApiTest, ::testing::Values("memory", "redis"),
                         [](const ::testing::TestParamInfo<std::string>& p) { return p.param; });

TEST(JobStoreChoice, OpensTheStoreTheUrlNamesAndRefusesBadUrls) {
  auto memory = open_job_store("", {}, {});
  ASSERT_TRUE(memory.ok());
  EXPECT_NE(dynamic_cast<InMemoryJobStore*>(memory->get()), nullptr);
  for (const char* bad : {"http://h:1", "redis://h", "memory"}) {
    auto r = open_job_store(bad, {}, {});
    ASSERT_FALSE(r.ok()) << bad;
    EXPECT_EQ(r.error().code, ErrorCode::kInvalidOption) << bad;
  }
}

}  // namespace
}  // namespace volseg::server
