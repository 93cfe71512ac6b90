#include "redis_client.h"

#include <hiredis/hiredis.h>
#include <openssl/sha.h>

#include <algorithm>
#include <charconv>
#include <cstdio>

namespace volseg::server {

std::string RedisAddress::text() const {
  return "redis://" + host + ":" + std::to_string(port) + "/" + std::to_string(db);
}

Expected<RedisAddress> parse_redis_url(std::string_view url) {
  const std::string_view scheme = "redis://";
  auto bad = [&](const std::string& why) {
    return service_error(Error{ErrorCode::kInvalidOption,
                               "--store '" + std::string(url) + "': " + why + " (expected redis://HOST:PORT[/DB])"});
  };
  if (url.substr(0, scheme.size()) != scheme) return bad("not a redis:// URL");
  std::string_view rest = url.substr(scheme.size());
  RedisAddress a;
  if (auto slash = rest.find('/'); slash != std::string_view::npos) {
    const std::string_view db = rest.substr(slash + 1);
    auto [p, ec] = std::from_chars(db.data(), db.data() + db.size(), a.db);
    if (db.empty() || ec != std::errc() || p != db.data() + db.size() || a.db < 0 || a.db > 15)
      return bad("the database '" + std::string(db) + "' is not a number 0..15");
    rest = rest.substr(0, slash);
  }
  const auto colon = rest.rfind(':');
  if (colon == std::string_view::npos || colon == 0) return bad("no HOST:PORT");
  a.host = std::string(rest.substr(0, colon));
  const std::string_view port = rest.substr(colon + 1);
  auto [p, ec] = std::from_chars(port.data(), port.data() + port.size(), a.port);
  if (ec != std::errc() || p != port.data() + port.size() || a.port < 1 || a.port > 65535)
    return bad("the port '" + std::string(port) + "' is not 1..65535");
  return a;
}

long long RedisReply::as_int(long long fallback) const {
  if (type == Type::kInteger) return integer;
  if (type != Type::kString && type != Type::kStatus) return fallback;
  long long v = 0;
  auto [p, ec] = std::from_chars(str.data(), str.data() + str.size(), v);
  return ec == std::errc() && p == str.data() + str.size() ? v : fallback;
}

RedisScript::RedisScript(std::string t) : text(std::move(t)) {
  unsigned char d[SHA_DIGEST_LENGTH];
  SHA1(reinterpret_cast<const unsigned char*>(text.data()), text.size(), d);
  char hex[2 * SHA_DIGEST_LENGTH + 1];
  for (int i = 0; i < SHA_DIGEST_LENGTH; ++i) std::snprintf(hex + 2 * i, 3, "%02x", d[i]);
  sha1 = hex;
}

namespace {

RedisReply convert(const redisReply* r) {
  RedisReply out;
  switch (r->type) {
    case REDIS_REPLY_STRING:
      out.type = RedisReply::Type::kString;
      out.str.assign(r->str, r->len);
      break;
    case REDIS_REPLY_STATUS:
      out.type = RedisReply::Type::kStatus;
      out.str.assign(r->str, r->len);
      break;
    case REDIS_REPLY_ERROR:
      out.type = RedisReply::Type::kError;
      out.str.assign(r->str, r->len);
      break;
    case REDIS_REPLY_INTEGER:
      out.type = RedisReply::Type::kInteger;
      out.integer = r->integer;
      break;
    case REDIS_REPLY_ARRAY:
      out.type = RedisReply::Type::kArray;
      for (size_t i = 0; i < r->elements; ++i) out.elements.push_back(convert(r->element[i]));
      break;
    default:
      out.type = RedisReply::Type::kNil;
  }
  return out;
}

timeval to_timeval(double s) {
  timeval tv;
  tv.tv_sec = static_cast<time_t>(s);
  tv.tv_usec = static_cast<suseconds_t>((s - static_cast<double>(tv.tv_sec)) * 1e6);
  return tv;
}

}  // namespace

RedisConnection::RedisConnection(RedisAddress address, double timeout_s)
    : address_(std::move(address)), timeout_s_(timeout_s) {}

RedisConnection::~RedisConnection() { drop(); }

void RedisConnection::drop() {
  if (ctx_) redisFree(ctx_);
  ctx_ = nullptr;
}

ServiceError RedisConnection::broken(const std::string& what) {
  std::string why = ctx_ && ctx_->err ? std::string(ctx_->errstr) : what;
  drop();
  return service_error(ServiceCode::kStoreUnavailable,
                       "the job store at " + address_.text() + " is unreachable: " + why);
}

std::optional<ServiceError> RedisConnection::connect() {
  if (ctx_) return std::nullopt;
  ctx_ = redisConnectWithTimeout(address_.host.c_str(), address_.port, to_timeval(timeout_s_));
  if (!ctx_) return broken("out of memory");
  if (ctx_->err) return broken("");
  redisSetTimeout(ctx_, to_timeval(timeout_s_));
  redisEnableKeepAlive(ctx_);
  if (address_.db != 0) {
    auto r = static_cast<redisReply*>(redisCommand(ctx_, "SELECT %d", address_.db));
    if (!r) return broken("SELECT failed");
    const bool ok = r->type != REDIS_REPLY_ERROR;
    std::string msg = ok ? "" : std::string(r->str, r->len);
    freeReplyObject(r);
    if (!ok) return broken("SELECT " + std::to_string(address_.db) + ": " + msg);
  }
  return std::nullopt;
}

void RedisConnection::set_timeout(double seconds) {
  timeout_s_ = seconds;
  if (ctx_) redisSetTimeout(ctx_, to_timeval(seconds));
}

Expected<std::vector<RedisReply>> RedisConnection::pipeline(
    const std::vector<std::vector<std::string>>& commands) {
  if (auto e = connect()) return *e;
  for (const auto& argv : commands) {
    std::vector<const char*> p;
    std::vector<size_t> n;
    for (const auto& a : argv) {
      p.push_back(a.data());
      n.push_back(a.size());
    }
    if (redisAppendCommandArgv(ctx_, static_cast<int>(p.size()), p.data(), n.data()) != REDIS_OK)
      return broken("cannot send " + argv.front());
  }
  std::vector<RedisReply> out;
  for (size_t i = 0; i < commands.size(); ++i) {
    void* raw = nullptr;
    if (redisGetReply(ctx_, &raw) != REDIS_OK || !raw) return broken("no reply to " + commands[i].front());
    out.push_back(convert(static_cast<redisReply*>(raw)));
    freeReplyObject(raw);
  }
  return out;
}

Expected<RedisReply> RedisConnection::command(const std::vector<std::string>& argv) {
  auto r = pipeline({argv});
  if (!r) return r.error();
  return std::move(r.value().front());
}

Expected<RedisReply> RedisConnection::eval(const RedisScript& script, const std::vector<std::string>& keys,
                                           const std::vector<std::string>& args) {
  std::vector<std::string> argv = {"EVALSHA", script.sha1, std::to_string(keys.size())};
  argv.insert(argv.end(), keys.begin(), keys.end());
  argv.insert(argv.end(), args.begin(), args.end());
  auto r = command(argv);
  if (r && r->error() && r->str.rfind("NOSCRIPT", 0) == 0) {
    argv[0] = "EVAL";
    argv[1] = script.text;
    return command(argv);
  }
  return r;
}

// ---- pool --------------------------------------------------------------------

RedisPool::RedisPool(RedisAddress address, double timeout_s)
    : address_(std::move(address)), timeout_s_(timeout_s) {}

RedisPool::~RedisPool() = default;

RedisPool::Lease::~Lease() {
  if (c_ && pool_) pool_->put(std::move(c_));
}

void RedisPool::put(std::unique_ptr<RedisConnection> c) {
  if (!c->connected()) return;  // broken: the next get() makes a new one
  std::lock_guard<std::mutex> lock(mutex_);
  if (idle_.size() < 16) idle_.push_back(std::move(c));
}

Expected<RedisPool::Lease> RedisPool::get() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!idle_.empty()) {
      auto c = std::move(idle_.back());
      idle_.pop_back();
      return Lease(*this, std::move(c));
    }
    if (outage_ && std::chrono::steady_clock::now() < retry_at_) return *outage_;
  }
  auto c = std::make_unique<RedisConnection>(address_, timeout_s_);
  auto ping = c->command({"PING"});
  if (!ping) {
    report(ping.error());
    return ping.error();
  }
  return Lease(*this, std::move(c));
}

void RedisPool::report(const std::optional<ServiceError>& failure) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!failure) {
    outage_.reset();
    backoff_s_ = 0;
    return;
  }
  outage_ = failure;
  backoff_s_ = std::clamp(backoff_s_ * 2, 0.1, 5.0);
  retry_at_ = std::chrono::steady_clock::now() +
              std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(backoff_s_));
  idle_.clear();  // they are likely broken too
}

std::optional<ServiceError> RedisPool::outage() {
  std::lock_guard<std::mutex> lock(mutex_);
  return outage_;
}

Expected<RedisReply> RedisPool::command(const std::vector<std::string>& argv) {
  auto c = get();
  if (!c) return c.error();
  auto r = (*c)->command(argv);
  report(r ? std::nullopt : std::optional<ServiceError>(r.error()));
  return r;
}

Expected<RedisReply> RedisPool::eval(const RedisScript& script, const std::vector<std::string>& keys,
                                     const std::vector<std::string>& args) {
  auto c = get();
  if (!c) return c.error();
  auto r = (*c)->eval(script, keys, args);
  report(r ? std::nullopt : std::optional<ServiceError>(r.error()));
  return r;
}

}  // namespace volseg::server
