// A small synchronous Redis client on hiredis (hiredis headers stay in
// redis_client.cpp): commands as argv vectors, replies as plain values, Lua
// scripts by SHA with a fallback to their text, and a pool of connections
// that reconnects with exponential backoff. Every failure to reach Redis is a
// ServiceError kStoreUnavailable naming the address and the cause.
#pragma once

#include <chrono>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "errors.h"

struct redisContext;  // hiredis

namespace volseg::server {

struct RedisAddress {
  std::string host = "127.0.0.1";
  int port = 6379;
  int db = 0;
  std::string text() const;  // redis://HOST:PORT/DB
};

// redis://HOST:PORT[/DB]; kInvalidOption naming what is wrong.
Expected<RedisAddress> parse_redis_url(std::string_view url);

struct RedisReply {
  enum class Type { kNil, kString, kInteger, kArray, kStatus, kError };
  Type type = Type::kNil;
  std::string str;  // kString, kStatus, kError
  long long integer = 0;
  std::vector<RedisReply> elements;

  bool nil() const { return type == Type::kNil; }
  bool error() const { return type == Type::kError; }
  // The integer, or a string holding one; fallback otherwise.
  long long as_int(long long fallback = 0) const;
};

struct RedisScript {
  explicit RedisScript(std::string text);
  std::string text, sha1;
};

// One connection; not thread-safe (RedisPool hands each caller its own).
class RedisConnection {
 public:
  RedisConnection(RedisAddress address, double timeout_s);
  ~RedisConnection();
  RedisConnection(const RedisConnection&) = delete;
  RedisConnection& operator=(const RedisConnection&) = delete;

  // One command. A Redis error reply is a reply of type kError; a connection
  // that is down (or breaks) is kStoreUnavailable, and the next call reconnects.
  Expected<RedisReply> command(const std::vector<std::string>& argv);
  // Several commands in one round trip, replies in order.
  Expected<std::vector<RedisReply>> pipeline(const std::vector<std::vector<std::string>>& commands);
  // EVALSHA, then EVAL when Redis does not know the script (after a restart).
  Expected<RedisReply> eval(const RedisScript& script, const std::vector<std::string>& keys,
                            const std::vector<std::string>& args);
  // Read timeout for the next commands (a blocking XREADGROUP needs more than its BLOCK).
  void set_timeout(double seconds);
  bool connected() const { return ctx_ != nullptr; }

 private:
  std::optional<ServiceError> connect();
  void drop();
  ServiceError broken(const std::string& what);

  RedisAddress address_;
  double timeout_s_;
  ::redisContext* ctx_ = nullptr;
};

// Connections made on demand, kept for reuse. After a failed connection the
// pool waits (100 ms doubling to 5 s) before it tries again, answering
// kStoreUnavailable meanwhile, so that an outage is not hammered.
class RedisPool {
 public:
  RedisPool(RedisAddress address, double timeout_s);
  ~RedisPool();

  class Lease {
   public:
    Lease(RedisPool& pool, std::unique_ptr<RedisConnection> c) : pool_(&pool), c_(std::move(c)) {}
    Lease(Lease&&) = default;
    ~Lease();
    RedisConnection* operator->() { return c_.get(); }
    RedisConnection& operator*() { return *c_; }

   private:
    RedisPool* pool_;
    std::unique_ptr<RedisConnection> c_;
  };

  // A connection, or kStoreUnavailable while Redis is unreachable (in backoff).
  Expected<Lease> get();
  // The last outage's error while it lasts; nullopt when the last call went through.
  std::optional<ServiceError> outage();
  // Called by the connections' users: a call failed to reach Redis / went through.
  void report(const std::optional<ServiceError>& failure);
  const RedisAddress& address() const { return address_; }

  // Shorthands: one command / script on a pooled connection.
  Expected<RedisReply> command(const std::vector<std::string>& argv);
  Expected<RedisReply> eval(const RedisScript& script, const std::vector<std::string>& keys,
                            const std::vector<std::string>& args);

 private:
  void put(std::unique_ptr<RedisConnection> c);

  const RedisAddress address_;
  const double timeout_s_;
  std::mutex mutex_;
  std::vector<std::unique_ptr<RedisConnection>> idle_;
  std::optional<ServiceError> outage_;
  std::chrono::steady_clock::time_point retry_at_{};
  double backoff_s_ = 0;
};

}  // namespace volseg::server
