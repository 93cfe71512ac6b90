// A redis-server process for the Redis store tests: on 127.0.0.1 (or a given
// address), a free port, its own directory, AOF on with fsync per write (so a
// SIGKILL loses nothing acknowledged). restart() keeps port and data.
#pragma once

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <filesystem>
#include <memory>
#include <string>
#include <thread>

#include "redis_client.h"
#include "server_process.h"

namespace volseg::test {

inline int free_port() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t n = sizeof a;
  int port = 0;
  if (bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 && getsockname(fd, reinterpret_cast<sockaddr*>(&a), &n) == 0)
    port = ntohs(a.sin_port);
  close(fd);
  return port;
}

inline bool have_redis_server() { return std::filesystem::exists(REDIS_SERVER_PATH); }

class RedisServer {
 public:
  // prefix: argv before redis-server's own (e.g. {"ip", "netns", "exec", NS}).
  explicit RedisServer(std::filesystem::path dir, std::string bind = "127.0.0.1",
                       std::vector<std::string> prefix = {})
      : dir_(std::move(dir)), bind_(std::move(bind)), prefix_(std::move(prefix)) {
    // A new server starts empty: a directory left by an earlier run (the job
    // API tests name theirs by pid, and pids come round) would reload its AOF.
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
    // free_port()'s port was free when asked: another test's server can take
    // it before ours binds, and then ours exits while the other answers.
    for (int attempt = 0; attempt < 5; ++attempt) {
      port_ = free_port();
      if (start_once()) return;
      stop_hard();
    }
    ADD_FAILURE() << "redis-server did not start on a free port\n" << log();
  }
  ~RedisServer() { stop_hard(); }

  int port() const { return port_; }
  std::string url() const { return "redis://" + bind_ + ":" + std::to_string(port_); }
  server::RedisAddress address() const { return {bind_, port_, 0}; }

  // Answers PING within timeout_s (asked from inside the prefix, e.g. its
  // namespace, with redis-cli), and is this object's process; false as soon as
  // that process has exited (its port taken).
  bool wait_ready(double timeout_s = 10) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (std::chrono::steady_clock::now() < end) {
      if (ping()) return true;
      if (process_ && process_->wait(0) != -1000) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return false;
  }
  void stop_hard() {
    if (!process_) return;
    process_->signal(SIGKILL);
    process_->wait(10);
    process_.reset();
  }
  void restart() {
    stop_hard();
    start_on_same_port();
  }
  std::string log() const { return slurp(dir_ / "redis.log"); }

 private:
  bool ping() const {
    if (prefix_.empty()) {  // the server on the port is ours: its process id is our child's
      server::RedisConnection c(address(), 0.5);
      auto r = c.command({"INFO", "server"});
      return r && process_ && r->str.find("process_id:" + std::to_string(process_->pid()) + "\r") != std::string::npos;
    }
    std::string cmd;
    for (const auto& a : prefix_) cmd += a + " ";
    cmd += "redis-cli -h " + bind_ + " -p " + std::to_string(port_) + " ping 2>/dev/null";
    FILE* p = popen(cmd.c_str(), "r");
    if (!p) return false;
    char buf[64] = {};
    const bool pong = fgets(buf, sizeof buf, p) && std::string(buf).rfind("PONG", 0) == 0;
    pclose(p);
    return pong;
  }
  void start() {
    std::vector<std::string> argv = prefix_;
    argv.insert(argv.end(), {REDIS_SERVER_PATH, "--port", std::to_string(port_), "--bind", bind_, "--dir", dir_.string(),
                             "--appendonly", "yes", "--appendfsync", "always", "--save", "", "--logfile",
                             (dir_ / "redis.log").string(), "--protected-mode", "no"});
    process_ = std::make_unique<Process>(argv, dir_ / "redis.stderr");
  }
  bool start_once() {
    start();
    return wait_ready();
  }
  void start_on_same_port() {
    start();
    EXPECT_TRUE(wait_ready()) << "redis-server did not start on port " << port_ << "\n" << log();
  }

  std::filesystem::path dir_;
  std::string bind_;
  std::vector<std::string> prefix_;
  int port_ = 0;
  std::unique_ptr<Process> process_;
};

}  // namespace volseg::test
