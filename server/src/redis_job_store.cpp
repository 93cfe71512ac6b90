#include "redis_job_store.h"

#include <unistd.h>

#include <algorithm>
#include <cinttypes>
#include <cstdio>

#include "convert.h"
#include "log.h"
#include "redis_codec.h"
#include "redis_scripts.h"

namespace volseg::server {
namespace {

namespace scripts = redis_scripts;

constexpr double kUploadStagingTtlS = 3600;  // an upload whose submit never happened expires
constexpr double kResultTtlSlackS = 300;      // results outlive the retention a little: the janitor evicts first

std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

std::string encode_code(const std::variant<ErrorCode, ServiceCode>& code) {
  if (const auto* c = std::get_if<ErrorCode>(&code)) return "c" + std::to_string(static_cast<int>(*c));
  return "s" + std::to_string(static_cast<int>(std::get<ServiceCode>(code)));
}

std::variant<ErrorCode, ServiceCode> decode_code(const std::string& s) {
  const int v = s.size() > 1 ? std::atoi(s.c_str() + 1) : static_cast<int>(ErrorCode::kInternal);
  if (!s.empty() && s[0] == 's') return static_cast<ServiceCode>(v);
  return static_cast<ErrorCode>(v);
}

Clock::time_point from_us(long long us) {
  return Clock::time_point(std::chrono::duration_cast<Clock::duration>(std::chrono::microseconds(us)));
}

using Fields = std::map<std::string, std::string>;

Fields to_fields(const RedisReply& flat) {
  Fields f;
  for (size_t i = 0; i + 1 < flat.elements.size(); i += 2) f[flat.elements[i].str] = flat.elements[i + 1].str;
  return f;
}

long long field_int(const Fields& f, const char* name) {
  auto it = f.find(name);
  return it == f.end() ? 0 : std::atoll(it->second.c_str());
}

const std::string& field(const Fields& f, const char* name) {
  static const std::string empty;
  auto it = f.find(name);
  return it == f.end() ? empty : it->second;
}

ServiceError redis_error(const RedisReply& r, const char* what) {
  return service_error(Error{ErrorCode::kInternal, std::string("Redis refused ") + what + ": " + r.str});
}

// "state|time µs|version|message"
std::optional<Transition> parse_transition(const std::string& s) {
  const auto a = s.find('|'), b = s.find('|', a + 1), c = s.find('|', b + 1);
  if (a == std::string::npos || b == std::string::npos || c == std::string::npos) return std::nullopt;
  Transition t;
  t.state = static_cast<JobState>(std::atoi(s.substr(0, a).c_str()));
  t.time = from_us(std::atoll(s.substr(a + 1, b - a - 1).c_str()));
  t.version = std::strtoull(s.substr(b + 1, c - b - 1).c_str(), nullptr, 10);
  t.message = s.substr(c + 1);
  return t;
}

}  // namespace

// ---- set-up ------------------------------------------------------------------

RedisJobStore::RedisJobStore(RedisStoreOptions options)
    : options_(std::move(options)), pool_(options_.address, options_.timeout_s), rng_(std::random_device{}()) {}

Result<std::unique_ptr<RedisJobStore>> RedisJobStore::open(RedisStoreOptions options) {
  if (options.store.queue_size == 0) return make_error(ErrorCode::kInvalidOption, "the queue size must be at least 1");
  if (options.prefix.empty()) return make_error(ErrorCode::kInvalidOption, "the Redis key prefix must not be empty");
  if (!(options.heartbeat_s > 0) || !(options.visibility_s >= 4 * options.heartbeat_s))
    return make_error(ErrorCode::kInvalidOption,
                      "the visibility timeout (" + num(options.visibility_s) +
                          " s) must be at least 4 heartbeats (" + num(options.heartbeat_s) + " s each)");
  if (options.chunk_bytes < 1024) return make_error(ErrorCode::kInvalidOption, "blob chunks must be at least 1 KiB");
  if (!(options.consumer_reap_s > 0))
    return make_error(ErrorCode::kInvalidOption, "the idle time after which a worker name is removed must be positive");
  std::unique_ptr<RedisJobStore> s(new RedisJobStore(std::move(options)));
  if (s->options_.consumer.empty()) {
    char host[256] = "host";
    gethostname(host, sizeof host - 1);
    s->options_.consumer = std::string(host) + "-" + std::to_string(getpid()) + "-" + s->random_hex(6);
  }
  if (!s->ensure_group()) {
    auto e = s->pool_.outage();
    log::warn("store.unavailable", {{"store", s->options_.address.text()},
                                    {"message", e ? e->message : std::string("cannot create the queue")}});
    s->was_down_ = true;
  }
  s->heartbeat_ = std::thread([p = s.get()] { p->heartbeat_loop(); });
  s->watcher_ = std::thread([p = s.get()] { p->watch_loop(); });
  return s;
}

Result<std::unique_ptr<RedisJobStore>> open_redis_store(const std::string& url, RedisStoreOptions options) {
  auto address = parse_redis_url(url);
  if (!address) return Error{ErrorCode::kInvalidOption, address.error().message};
  options.address = address.value();
  return RedisJobStore::open(std::move(options));
}

RedisJobStore::~RedisJobStore() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = workers_closed_ = true;
  }
  cv_.notify_all();
  if (heartbeat_.joinable()) heartbeat_.join();
  if (watcher_.joinable()) watcher_.join();
  // A worker leaves the group unless it still holds a message (an outcome it
  // could not store): that one is taken over, and the name reaped later.
  if (claimed_ && !was_down_) (void)reap_consumers(true);
}

uint64_t RedisJobStore::reap_consumers(bool leaving) {
  auto r = pool_.eval(scripts::reap_consumers(), {},
                      {options_.prefix, std::to_string(static_cast<long long>(options_.consumer_reap_s * 1000)),
                       leaving ? options_.consumer : std::string()});
  if (!r || r->error()) return 0;
  const auto n = static_cast<uint64_t>(r->as_int());
  if (n > 0) log::info("store.consumers_removed", {{"removed", n}, {"leaving", leaving}});
  return n;
}

std::string RedisJobStore::random_hex(int digits) {
  std::lock_guard<std::mutex> lock(mutex_);
  std::string out;
  for (int i = 0; i < digits; ++i) out += "0123456789abcdef"[rng_() & 15];
  return out;
}

bool RedisJobStore::ensure_group() {
  auto r = pool_.command({"XGROUP", "CREATE", key("queue"), "workers", "0", "MKSTREAM"});
  return r && (!r->error() || r->str.rfind("BUSYGROUP", 0) == 0);
}

// ---- blobs -------------------------------------------------------------------

std::string RedisJobStore::blob_key(const std::string& name, uint64_t i) const {
  return key("blob:") + name + ":" + std::to_string(i);
}

Expected<std::string> RedisJobStore::put_blob(const std::string& data, double ttl_s, uint64_t& chunks,
                                              std::string& name) {
  name = random_hex(16);
  chunks = std::max<uint64_t>(1, (data.size() + options_.chunk_bytes - 1) / options_.chunk_bytes);
  const std::string px = std::to_string(static_cast<long long>(ttl_s * 1000));
  std::vector<std::vector<std::string>> cmds;
  for (uint64_t i = 0; i < chunks; ++i) {
    const uint64_t at = i * options_.chunk_bytes;
    cmds.push_back({"SET", blob_key(name, i), data.substr(at, std::min<uint64_t>(options_.chunk_bytes, data.size() - at)),
                    "PX", px});
  }
  auto c = pool_.get();
  if (!c) return c.error();
  auto r = (*c)->pipeline(cmds);
  pool_.report(r ? std::nullopt : std::optional<ServiceError>(r.error()));
  if (!r) return r.error();
  for (const auto& x : *r)
    if (x.error()) return redis_error(x, "a blob chunk");
  return name;
}

Expected<std::string> RedisJobStore::get_blob(const std::string& name, uint64_t chunks) {
  std::vector<std::vector<std::string>> cmds;
  for (uint64_t i = 0; i < chunks; ++i) cmds.push_back({"GET", blob_key(name, i)});
  auto c = pool_.get();
  if (!c) return c.error();
  auto r = (*c)->pipeline(cmds);
  pool_.report(r ? std::nullopt : std::optional<ServiceError>(r.error()));
  if (!r) return r.error();
  std::string out;
  for (uint64_t i = 0; i < chunks; ++i) {
    if ((*r)[i].nil() || (*r)[i].error())
      return service_error(ServiceCode::kEvicted, "chunk " + std::to_string(i) + " of " + std::to_string(chunks) +
                                                      " of blob " + name + " is gone from the store (expired)");
    out += (*r)[i].str;
  }
  return out;
}

void RedisJobStore::delete_blob(const std::string& name, uint64_t chunks) {
  if (name.empty()) return;
  std::vector<std::string> argv = {"DEL"};
  for (uint64_t i = 0; i < chunks; ++i) argv.push_back(blob_key(name, i));
  (void)pool_.command(argv);
}

// ---- snapshots ----------------------------------------------------------------

Expected<std::shared_ptr<const JobResult>> RedisJobStore::load_result(const std::string& id, const Fields& h) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& [k, r] : results_)
      if (k == id) return r;
  }
  auto bytes = get_blob(field(h, "rblob"), static_cast<uint64_t>(field_int(h, "rchunks")));
  if (!bytes) {
    if (auto* c = std::get_if<ServiceCode>(&bytes.error().code); c && *c == ServiceCode::kEvicted)
      return service_error(ServiceCode::kEvicted, "job " + id + "'s result expired from the store (" +
                                                      bytes.error().message + ")");
    return bytes.error();
  }
  auto decoded = decode_result(*bytes);
  if (!decoded) return decoded.error();
  auto result = std::make_shared<const JobResult>(std::move(decoded.value()));
  std::lock_guard<std::mutex> lock(mutex_);
  results_.emplace_front(id, result);
  if (results_.size() > 8) results_.pop_back();  // immutable once written: a small cache per process
  return std::shared_ptr<const JobResult>(result);
}

Expected<JobSnapshot> RedisJobStore::parse_snapshot(const RedisReply& entry, bool with_result) {
  if (entry.elements.size() < 3) return service_error(Error{ErrorCode::kInternal, "a malformed job record in Redis"});
  const Fields h = to_fields(entry.elements[0]);
  JobSnapshot s;
  s.id = field(h, "id");
  s.seq = static_cast<uint64_t>(field_int(h, "seq"));
  s.state = static_cast<JobState>(field_int(h, "state"));
  s.spec.idempotency_key = field(h, "key");
  s.spec.client_label = field(h, "label");
  s.spec.input_name = field(h, "iname");
  s.spec.options_wire = field(h, "opts");
  s.spec.part_format = static_cast<MeshFormat>(field_int(h, "pfmt"));
  s.spec.input_bytes = static_cast<uint64_t>(field_int(h, "ibytes"));
  s.spec.input_faces = static_cast<uint64_t>(field_int(h, "ifaces"));
  s.stage = field(h, "stage");
  s.progress = std::atof(field(h, "progress").c_str());
  s.cancel_requested = field(h, "cancel") == "1";
  s.create_time = from_us(field_int(h, "ctime"));
  if (long long t = field_int(h, "stime")) s.start_time = from_us(t);
  if (long long t = field_int(h, "etime")) s.end_time = from_us(t);
  if (!field(h, "ecode").empty()) s.error = ServiceError{decode_code(field(h, "ecode")), field(h, "emsg")};
  s.version = static_cast<uint64_t>(field_int(h, "version"));
  for (const auto& t : entry.elements[1].elements)
    if (auto tr = parse_transition(t.str)) s.transitions.push_back(std::move(*tr));
  if (s.state == JobState::kQueued && entry.elements[2].integer >= 0)
    s.queue_position = static_cast<uint32_t>(entry.elements[2].integer);
  if (with_result && s.state == JobState::kSucceeded) {
    auto r = load_result(s.id, h);
    if (!r) return r.error();
    s.result = std::move(r.value());
  }
  return s;
}

Expected<JobSnapshot> RedisJobStore::get_impl(const std::string& id, bool with_result) {
  auto r = pool_.eval(scripts::get(), {}, {options_.prefix, id});
  if (!r) return r.error();
  if (r->error()) return redis_error(*r, "GetJob");
  const long long kind = r->elements.empty() ? 0 : r->elements[0].as_int();
  if (kind == 2) return service_error(ServiceCode::kEvicted, "job " + id + " was evicted: " + r->elements[1].str);
  if (kind != 1) return service_error(ServiceCode::kNotFound, "no job with id '" + id + "'");
  RedisReply entry;
  entry.elements.assign(r->elements.begin() + 1, r->elements.end());
  return parse_snapshot(entry, with_result);
}

// ---- API side ----------------------------------------------------------------

Expected<JobSnapshot> RedisJobStore::submit(JobSpec spec) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (intake_closed_)
      return service_error(ServiceCode::kShuttingDown, "the server is shutting down and accepts no new jobs");
  }
  if (!spec.input) return service_error(Error{ErrorCode::kInternal, "submit without an input mesh"});
  uint64_t chunks = 0;
  std::string name;
  if (auto put = put_blob(encode_mesh(*spec.input), kUploadStagingTtlS, chunks, name); !put) return put.error();
  auto r = pool_.eval(scripts::submit(), {},
                      {options_.prefix, random_hex(8), std::to_string(options_.store.queue_size), spec.idempotency_key,
                       spec.client_label, spec.input_name, spec.options_wire,
                       std::to_string(static_cast<int>(spec.part_format)), std::to_string(spec.input_bytes),
                       std::to_string(spec.input_faces), name, std::to_string(chunks)});
  if (!r || r->error() || r->elements.size() != 2) {
    delete_blob(name, chunks);
    if (!r) return r.error();
    return redis_error(*r, "SubmitJob");
  }
  const std::string& what = r->elements[0].str;
  const std::string& arg = r->elements[1].str;
  if (what != "ok") delete_blob(name, chunks);
  if (what == "full")
    return service_error(ServiceCode::kQueueFull, arg + " jobs are waiting, the limit (--queue-size) is " +
                                                      std::to_string(options_.store.queue_size) + "; retry later");
  if (what == "exists")
    return service_error(ServiceCode::kAlreadyExists, "idempotency key '" + spec.idempotency_key +
                                                          "' belongs to job " + arg + ", submitted with different options");
  return get_impl(arg, false);
}

Expected<std::optional<JobSnapshot>> RedisJobStore::find_by_key(const std::string& k,
                                                                const std::string& options_wire) {
  auto id = pool_.command({"GET", key("key:") + k});
  if (!id) return id.error();
  if (id->nil()) return std::optional<JobSnapshot>{};
  auto snap = get_impl(id->str, false);
  if (!snap) {
    const auto* c = std::get_if<ServiceCode>(&snap.error().code);
    if (c && (*c == ServiceCode::kNotFound || *c == ServiceCode::kEvicted)) return std::optional<JobSnapshot>{};
    return snap.error();
  }
  if (snap->spec.options_wire != options_wire)
    return service_error(ServiceCode::kAlreadyExists, "idempotency key '" + k + "' belongs to job " + snap->id +
                                                          ", submitted with different options");
  return std::optional<JobSnapshot>(std::move(snap.value()));
}

Expected<JobSnapshot> RedisJobStore::get(const std::string& id) { return get_impl(id, true); }

ListPage RedisJobStore::list(const ListQuery& query) {
  ListPage page;
  int mask = query.states.empty() ? 31 : 0;
  for (JobState s : query.states) mask |= 1 << static_cast<int>(s);
  auto r = pool_.eval(scripts::list(), {},
                      {options_.prefix, std::to_string(query.after_seq),
                       std::to_string(std::max<uint32_t>(1, query.page_size)), std::to_string(mask)});
  if (!r || r->error() || r->elements.size() != 2) {
    page.error = r ? redis_error(*r, "ListJobs") : r.error();
    return page;
  }
  page.next_after_seq = static_cast<uint64_t>(r->elements[0].as_int());
  for (const auto& e : r->elements[1].elements) {
    auto s = parse_snapshot(e, false);
    if (!s) {
      page.error = s.error();
      page.jobs.clear();
      return page;
    }
    page.jobs.push_back(std::move(s.value()));
  }
  return page;
}

Expected<JobSnapshot> RedisJobStore::cancel(const std::string& id) {
  auto r = pool_.eval(scripts::cancel(), {}, {options_.prefix, id, encode_code(ErrorCode::kCancelled)});
  if (!r) return r.error();
  if (r->error()) return redis_error(*r, "CancelJob");
  return get_impl(id, true);  // kNotFound / kEvicted when the script found no job
}

// ---- subscriptions -------------------------------------------------------------

uint64_t RedisJobStore::subscribe(const std::string& id, std::function<void()> on_change) {
  auto exists = pool_.command({"EXISTS", key("job:") + id});
  if (!exists || exists->as_int() != 1) return 0;
  // Changes after this entry wake the subscriber; earlier ones its caller read with get().
  auto last = pool_.command({"XREVRANGE", key("ev:") + id, "+", "-", "COUNT", "1"});
  std::string last_id = "0-0";
  if (last && !last->elements.empty() && !last->elements[0].elements.empty())
    last_id = last->elements[0].elements[0].str;
  std::lock_guard<std::mutex> lock(subs_mutex_);
  last_event_.try_emplace(id, last_id);
  return subs_.add(id, std::move(on_change));
}

void RedisJobStore::unsubscribe(uint64_t token) {
  const std::string id = subs_.remove(token);
  std::lock_guard<std::mutex> lock(subs_mutex_);
  if (!id.empty() && !subs_.watched(id)) last_event_.erase(id);
}

void RedisJobStore::watch_loop() {
  RedisConnection conn(options_.address, options_.timeout_s + 1);
  const std::string ev = key("ev:");
  for (;;) {
    std::vector<std::string> argv = {"XREAD", "COUNT", "64", "BLOCK", "200", "STREAMS"};
    {
      std::unique_lock<std::mutex> lock(mutex_);
      if (stopping_) return;
    }
    {
      std::lock_guard<std::mutex> lock(subs_mutex_);
      std::vector<std::string> ids;
      for (const auto& [job, last] : last_event_) {
        argv.push_back(ev + job);
        ids.push_back(last);
      }
      argv.insert(argv.end(), ids.begin(), ids.end());
    }
    if (argv.size() == 6) {
      std::unique_lock<std::mutex> lock(mutex_);
      cv_.wait_for(lock, std::chrono::milliseconds(50));
      continue;
    }
    auto r = conn.command(argv);
    if (!r || r->error()) {
      std::unique_lock<std::mutex> lock(mutex_);
      cv_.wait_for(lock, std::chrono::milliseconds(200));
      continue;
    }
    Subscribers::Batch wake;
    {
      std::lock_guard<std::mutex> lock(subs_mutex_);
      for (const auto& stream : r->elements) {
        if (stream.elements.size() < 2 || stream.elements[1].elements.empty()) continue;
        const std::string job = stream.elements[0].str.substr(ev.size());
        auto it = last_event_.find(job);
        if (it == last_event_.end()) continue;
        it->second = stream.elements[1].elements.back().elements[0].str;
        subs_.of(job, wake);
      }
    }
    Subscribers::run(wake);
  }
}

// ---- worker side ----------------------------------------------------------------

void RedisJobStore::wait_backoff(double& backoff_s) {
  backoff_s = std::clamp(backoff_s * 2, 0.1, 5.0);
  std::unique_lock<std::mutex> lock(mutex_);
  cv_.wait_for(lock, std::chrono::duration<double>(backoff_s), [&] { return workers_closed_; });
}

std::optional<ClaimedJob> RedisJobStore::claim() {
  double backoff = 0;
  const std::string vis_ms = std::to_string(static_cast<long long>(options_.visibility_s * 1000));
  claimed_ = true;
  for (;;) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (workers_closed_) return std::nullopt;
    }
    std::vector<std::pair<std::string, std::string>> msgs;  // message id, job id
    {
      auto lease = pool_.get();
      if (!lease) {
        wait_backoff(backoff);
        continue;
      }
      RedisConnection& c = **lease;
      // A message whose worker stopped heartbeating first, then a new one.
      auto r = c.command({"XAUTOCLAIM", key("queue"), "workers", options_.consumer, vis_ms, "0-0", "COUNT", "1"});
      const RedisReply* entries = nullptr;
      if (r && !r->error() && r->elements.size() >= 2 && !r->elements[1].elements.empty()) {
        entries = &r->elements[1];
      } else if (r && !r->error()) {
        c.set_timeout(options_.timeout_s + 1);
        r = c.command({"XREADGROUP", "GROUP", "workers", options_.consumer, "COUNT", "1", "BLOCK", "1000",
                       "STREAMS", key("queue"), ">"});
        c.set_timeout(options_.timeout_s);
        if (r && !r->error() && !r->nil() && !r->elements.empty() && r->elements[0].elements.size() >= 2)
          entries = &r->elements[0].elements[1];
      }
      pool_.report(r ? std::nullopt : std::optional<ServiceError>(r.error()));
      if (!r || r->error()) {
        if (r && r->str.rfind("NOGROUP", 0) == 0) ensure_group();  // Redis lost its data: a new queue
        else if (r) log::warn("store.claim_failed", {{"message", r->str}});
        wait_backoff(backoff);
        continue;
      }
      backoff = 0;
      if (entries)
        for (const auto& e : entries->elements) {
          if (e.elements.size() < 2 || e.elements[1].elements.size() < 2) {
            (void)c.command({"XACK", key("queue"), "workers", e.elements.empty() ? "0-0" : e.elements[0].str});
            continue;
          }
          msgs.emplace_back(e.elements[0].str, e.elements[1].elements[1].str);
        }
    }
    for (const auto& [msg, id] : msgs)
      if (auto job = start(id, msg)) return job;
  }
}

std::optional<ClaimedJob> RedisJobStore::start(const std::string& id, const std::string& msg) {
  auto r = pool_.eval(scripts::start(), {}, {options_.prefix, id, options_.consumer, msg});
  if (!r || r->error()) {
    log::warn("store.start_failed", {{"job_id", id}, {"message", r ? r->str : r.error().message}});
    return std::nullopt;  // the message stays pending: it is claimed again after the visibility timeout
  }
  if (r->nil() || r->elements.size() < 10) return std::nullopt;  // final or gone: dropped
  const auto& f = r->elements;
  ClaimedJob job;
  job.id = id;
  job.context = std::make_shared<Context>();
  job.spec.idempotency_key = f[0].str;
  job.spec.client_label = f[1].str;
  job.spec.input_name = f[2].str;
  job.spec.options_wire = f[3].str;
  job.spec.part_format = static_cast<MeshFormat>(f[4].as_int());
  job.spec.input_bytes = static_cast<uint64_t>(f[5].as_int());
  job.spec.input_faces = static_cast<uint64_t>(f[6].as_int());
  {
    std::lock_guard<std::mutex> lock(mutex_);
    Running& run = running_[id];
    run.msg = msg;
    run.context = job.context;
  }
  if (f[9].str == "1") job.context->cancel();
  // The options and the upload, decoded here; a job that cannot be read ends FAILED, visibly.
  std::optional<ServiceError> bad;
  v1::SegmentOptions proto;
  if (!proto.ParseFromString(job.spec.options_wire)) bad = service_error(Error{ErrorCode::kInternal, "stored options do not parse"});
  if (!bad) {
    if (auto core = to_core(proto)) job.spec.options = core->options;
    else bad = core.error();
  }
  if (!bad) {
    auto bytes = get_blob(f[7].str, static_cast<uint64_t>(f[8].as_int()));
    if (!bytes) {
      bad = bytes.error();
    } else if (auto mesh = decode_mesh(*bytes)) {
      job.spec.input = std::make_shared<const AttributedMesh>(std::move(mesh.value()));
    } else {
      bad = mesh.error();
    }
  }
  if (!bad) return job;
  log::error("job.unreadable", {{"job_id", id}, {"message", bad->message}});
  JobOutcome out;
  out.error = Error{ErrorCode::kInternal, "the job's stored upload or options cannot be read: " + bad->message};
  finish(id, std::move(out));
  return std::nullopt;
}

void RedisJobStore::progress(const std::string& id, std::string_view stage, double fraction) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = running_.find(id);
    if (it == running_.end()) return;
    Running& r = it->second;
    // Coalesce as the in-memory store: a new stage, the end of one, or ≥1% after ≥100 ms.
    const auto now = std::chrono::steady_clock::now();
    const bool new_stage = r.stage != stage;
    r.stage = std::string(stage);
    if (!(new_stage || fraction >= 1 ||
          (fraction - r.notified_progress >= 0.01 && now - r.last_notify >= std::chrono::milliseconds(100))))
      return;
    r.last_notify = now;
    r.notified_progress = fraction;
  }
  (void)pool_.eval(scripts::progress(), {}, {options_.prefix, options_.consumer, id, std::string(stage), num(fraction)});
}

void RedisJobStore::finish(const std::string& id, JobOutcome outcome) {
  Running run;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = running_.find(id);
    if (it == running_.end()) return;
    run = it->second;
  }
  end_run(id, outcome, run);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    running_.erase(id);
  }
  cv_.notify_all();
}

void RedisJobStore::end_run(const std::string& id, const JobOutcome& outcome, const Running& run) {
  if (run.lost) {
    log::warn("job.taken_over", {{"job_id", id}, {"message", std::string("another worker owns the job now; this run's outcome is dropped")}});
    return;
  }
  const bool cancelled = !outcome.result && outcome.error && outcome.error->code == ErrorCode::kCancelled;
  std::string blob;
  uint64_t chunks = 0, bytes = 0;
  std::string state, code, emsg, msg;
  if (outcome.result) {
    state = std::to_string(static_cast<int>(JobState::kSucceeded));
    msg = "succeeded";
    bytes = outcome.result->retained_bytes();
  } else {
    const Error e = outcome.error.value_or(Error{ErrorCode::kInternal, "the worker returned no result"});
    state = std::to_string(static_cast<int>(cancelled ? JobState::kCancelled : JobState::kFailed));
    code = encode_code(e.code);
    emsg = e.message;
    msg = cancelled ? e.message : std::string(error_code_name(e.code)) + ": " + e.message;
  }
  // Until Redis takes it (or a minute): otherwise the message stays pending and another worker runs the job again.
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  double backoff = 0;
  for (;;) {
    Expected<RedisReply> r = service_error(ServiceCode::kStoreUnavailable, "not tried");
    if (cancelled && run.hand_back) {
      r = pool_.eval(scripts::release(), {}, {options_.prefix, options_.consumer, id,
                                              "handed back by " + options_.consumer + ": the worker is shutting down",
                                              encode_code(ErrorCode::kCancelled)});
    } else {
      if (outcome.result && blob.empty()) {
        auto put = put_blob(encode_result(*outcome.result), options_.store.retention_s + kResultTtlSlackS, chunks, blob);
        if (!put) {
          blob.clear();
          r = put.error();
        }
      }
      if (!outcome.result || !blob.empty())
        r = pool_.eval(scripts::finish(), {}, {options_.prefix, options_.consumer, id, state, code, emsg, msg, blob,
                                               std::to_string(chunks), std::to_string(bytes)});
    }
    if (r && !r->error()) {
      if (r->as_int() == 0) {
        delete_blob(blob, chunks);
        log::warn("job.taken_over", {{"job_id", id}, {"message", std::string("another worker owns the job now; this run's outcome is dropped")}});
      } else if (cancelled && run.hand_back && r->as_int() == 1) {
        log::info("job.handed_back", {{"job_id", id}});
      }
      return;
    }
    const std::string why = r ? r->str : r.error().message;
    if (std::chrono::steady_clock::now() > give_up) {
      log::error("job.outcome_not_stored", {{"job_id", id}, {"message", why + "; another worker will run the job again"}});
      return;
    }
    log::warn("job.outcome_retry", {{"job_id", id}, {"message", why}});
    backoff = std::clamp(backoff * 2, 0.1, 5.0);
    std::this_thread::sleep_for(std::chrono::duration<double>(backoff));
  }
}

void RedisJobStore::heartbeat_loop() {
  auto last_ping = std::chrono::steady_clock::now(), last_renew = last_ping, last_reap = last_ping;
  // Cancel flags are read every heartbeat; claims (a write, an fsync with
  // appendfsync always) are renewed four times per visibility timeout.
  const auto renew_every = std::chrono::duration<double>(options_.visibility_s / 4);
  for (;;) {
    std::vector<std::string> args = {options_.prefix, options_.consumer, "0"};
    std::vector<std::string> ids;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      cv_.wait_for(lock, std::chrono::duration<double>(options_.heartbeat_s), [&] { return stopping_; });
      if (stopping_) return;
      for (const auto& [id, r] : running_)
        if (!r.lost) {
          args.push_back(id);
          args.push_back(r.msg);
          ids.push_back(id);
        }
    }
    const auto now = std::chrono::steady_clock::now();
    if (claimed_ && now - last_reap >= std::chrono::minutes(1)) {  // crashed workers' names
      last_reap = now;
      (void)reap_consumers(false);
    }
    if (ids.empty() && now - last_ping < std::chrono::seconds(1)) continue;
    if (now - last_renew >= renew_every) {
      args[2] = "1";
      last_renew = now;
    }
    Expected<RedisReply> r = ids.empty() ? pool_.command({"PING"}) : pool_.eval(scripts::heartbeat(), {}, args);
    last_ping = now;
    // Health: say once when Redis went away and when it came back.
    const bool down = !r;
    if (down != was_down_.exchange(down)) {
      if (down) log::warn("store.unavailable", {{"store", options_.address.text()}, {"message", r.error().message}});
      else log::info("store.reconnected", {{"store", options_.address.text()}});
      if (!down) ensure_group();
    }
    if (!r || r->error() || ids.empty()) continue;
    std::lock_guard<std::mutex> lock(mutex_);
    for (size_t i = 0; i < ids.size() && i < r->elements.size(); ++i) {
      auto it = running_.find(ids[i]);
      if (it == running_.end()) continue;
      const long long flag = r->elements[i].as_int();
      if (flag == 1) it->second.context->cancel();
      if (flag == -1) {
        it->second.lost = true;  // taken over: stop working on it
        it->second.context->cancel();
      }
    }
  }
}

// ---- life cycle ---------------------------------------------------------------

void RedisJobStore::close_intake() {
  std::lock_guard<std::mutex> lock(mutex_);
  intake_closed_ = true;
}

void RedisJobStore::cancel_all(const std::string& reason, bool running) {
  // Queued jobs are the shared queue's, not this process': they stay. Running
  // ones stop and go back to the queue (end_run releases them).
  if (!running) return;
  std::lock_guard<std::mutex> lock(mutex_);
  for (auto& [id, r] : running_) {
    r.hand_back = true;
    r.context->cancel();
    log::info("job.handing_back", {{"job_id", id}, {"reason", reason}});
  }
}

void RedisJobStore::close_workers() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    workers_closed_ = true;
  }
  cv_.notify_all();
}

void RedisJobStore::evict(Clock::time_point) {
  const auto& s = options_.store;
  (void)pool_.eval(scripts::evict(), {},
                   {options_.prefix, std::to_string(static_cast<long long>(s.retention_s * 1000)),
                    std::to_string(s.retention_bytes), std::to_string(static_cast<long long>(options_.tombstone_ttl_s)),
                    std::to_string(static_cast<long long>(s.retention_s)), std::to_string(s.retention_bytes >> 20)});
}

StoreStats RedisJobStore::stats() {
  StoreStats st;
  auto c = pool_.get();
  if (!c) return st;
  auto r = (*c)->pipeline({{"ZCARD", key("queued")}, {"ZCARD", key("running")}, {"ZCARD", key("done")},
                           {"GET", key("bytes")}, {"GET", key("evicted")}});
  pool_.report(r ? std::nullopt : std::optional<ServiceError>(r.error()));
  if (!r) return st;
  st.queued = static_cast<size_t>((*r)[0].as_int());
  st.running = static_cast<size_t>((*r)[1].as_int());
  st.retained = static_cast<size_t>((*r)[2].as_int());
  st.retained_bytes = static_cast<uint64_t>((*r)[3].as_int());
  st.evicted = static_cast<uint64_t>((*r)[4].as_int());
  return st;
}

std::optional<ServiceError> RedisJobStore::unavailable() { return pool_.outage(); }

}  // namespace volseg::server
