// Several hosts on one machine: Redis, two front ends, two workers and the
// client each in a network namespace of their own, joined by veth pairs on a
// bridge (in a hub namespace), every address inside namespaces this test makes
// and removes. The guarantees of redis_e2e_test across real interfaces:
// submit on A, watch and fetch on B, a killed worker's job finished by the
// other, cancel across hosts, a Redis restart. Skipped (with the reason) where
// namespaces cannot be made (not root, no `ip`, a sandbox without CAP_NET_ADMIN).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <nlohmann/json.hpp>

#include "redis_cluster.h"
#include "test_support.h"
#include "volseg/fixtures.h"
#include "volseg/io.h"

namespace volseg {
namespace {

namespace fs = std::filesystem;
constexpr const char* kIp = "/usr/sbin/ip";

// Output and exit code of a shell command.
std::pair<int, std::string> sh(const std::string& cmd) {
  std::string out;
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return {-1, ""};
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  const int status = pclose(p);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

// Namespaces "<tag>-<node>" with 10.224.0.<i+1>/24 on a veth whose peer sits on
// the bridge of "<tag>-hub". The destructor removes them all (and so the veths).
class Hosts {
 public:
  explicit Hosts(const std::vector<std::string>& nodes) : tag_("v24" + std::to_string(getpid() % 100000)) {
    if (getuid() != 0) {
      why_ = "network namespaces need root (uid " + std::to_string(getuid()) + ")";
      return;
    }
    if (!fs::exists(kIp)) {
      why_ = std::string(kIp) + " is missing (iproute2)";
      return;
    }
    if (!run("netns add " + ns("hub")) || !run("-n " + ns("hub") + " link add br0 type bridge") ||
        !run("-n " + ns("hub") + " link set br0 up"))
      return;
    for (size_t i = 0; i < nodes.size(); ++i) {
      const std::string n = ns(nodes[i]), v = tag_ + "v" + std::to_string(i), p = tag_ + "p" + std::to_string(i);
      const std::string addr = "10.224.0." + std::to_string(i + 1);
      if (!run("netns add " + n) || !run("link add " + v + " type veth peer name " + p) ||
          !run("link set " + v + " netns " + n) || !run("link set " + p + " netns " + ns("hub")) ||
          !run("-n " + ns("hub") + " link set " + p + " master br0") || !run("-n " + ns("hub") + " link set " + p + " up") ||
          !run("-n " + n + " addr add " + addr + "/24 dev " + v) || !run("-n " + n + " link set " + v + " up") ||
          !run("-n " + n + " link set lo up"))
        return;
      addresses_[nodes[i]] = addr;
    }
    ok_ = true;
  }
  ~Hosts() {
    for (const auto& n : made_) sh(std::string(kIp) + " netns del " + n);
  }
  bool ok() const { return ok_; }
  const std::string& why() const { return why_; }
  std::string ns(const std::string& node) const { return tag_ + "-" + node; }
  std::string address(const std::string& node) const { return addresses_.at(node); }
  std::vector<std::string> exec(const std::string& node) const { return {kIp, "netns", "exec", ns(node)}; }

 private:
  bool run(const std::string& args) {
    auto [code, out] = sh(std::string(kIp) + " " + args);
    if (code != 0 && why_.empty()) why_ = "ip " + args + ": " + out;
    if (code == 0 && args.rfind("netns add ", 0) == 0) made_.push_back(args.substr(10));
    return code == 0;
  }
  std::string tag_, why_;
  bool ok_ = false;
  std::vector<std::string> made_;
  std::map<std::string, std::string> addresses_;
};

class RedisNetns : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!test::have_redis_server()) GTEST_SKIP() << "redis-server not installed (scripts/install-deps.sh installs it)";
    hosts_ = std::make_unique<Hosts>(std::vector<std::string>{"redis", "a", "b", "w1", "w2", "client"});
    if (!hosts_->ok()) GTEST_SKIP() << "cannot make network namespaces here: " << hosts_->why();
    dir_ = test::temp_dir();
    input_ = (dir_ / "sphere.drc").string();
    ASSERT_TRUE(write_mesh(input_, fixtures::sphere_with_cap(25, 3)).ok());
  }
  // `volseg ARGS` in the client's namespace.
  std::pair<int, std::string> cli(const std::string& args) {
    return sh(std::string(kIp) + " netns exec " + hosts_->ns("client") + " " + VOLSEG_CLI_PATH + " " + args);
  }
  std::string state(const std::string& id, const std::string& server) {
    auto [code, out] = cli("jobs get " + id + " --json --server " + server);
    auto j = nlohmann::json::parse(out, nullptr, false);
    if (code != 0 || !j.is_object() || !j.contains("state")) return "";
    std::string s = j["state"];
    return s.rfind("JOB_STATE_", 0) == 0 ? s.substr(10) : s;
  }
  std::string submit(const std::string& server, uint64_t tets) {
    auto [code, out] = cli("submit " + input_ + " --server " + server + " --detach -q --target-tets " + std::to_string(tets));
    EXPECT_EQ(code, 0) << out;
    while (!out.empty() && out.back() == '\n') out.pop_back();
    return code == 0 ? out : "";
  }
  bool ends(const std::string& id, const std::string& server, const std::string& s, double seconds) {
    return test::eventually([&] { return state(id, server) == s; }, seconds, test::kClusterPoll);
  }

  std::unique_ptr<Hosts> hosts_;  // first: removed after the processes below are gone
  fs::path dir_;
  std::string input_;
};

TEST_F(RedisNetns, FrontEndsAndWorkersOnSeparateHostsKeepTheGuarantees) {
  // redis-server in its namespace; its readiness probed from there with redis-cli.
  auto redis = std::make_unique<test::RedisServer>(dir_ / "redis", hosts_->address("redis"), hosts_->exec("redis"));
  const std::string url = redis->url();
  test::FrontEnd a(url, dir_ / "a.log", hosts_->exec("a"), hosts_->address("a"));
  test::FrontEnd b(url, dir_ / "b.log", hosts_->exec("b"), hosts_->address("b"));
  auto w1 = std::make_unique<test::Worker>(url, dir_ / "w1.log", hosts_->exec("w1"));
  ASSERT_FALSE(a.grpc().empty());
  EXPECT_EQ(a.grpc().rfind(hosts_->address("a"), 0), 0u) << a.grpc();

  // Submit on A, watch and fetch on B.
  const std::string first = submit(a.grpc(), 3000);
  ASSERT_FALSE(first.empty());
  auto [wc, wout] = cli("jobs watch " + first + " -q --server " + b.grpc());
  EXPECT_EQ(wc, 0) << wout;
  auto [fc, fout] = cli("jobs fetch " + first + " -o " + (dir_ / "out").string() + " --server " + b.grpc());
  ASSERT_EQ(fc, 0) << fout;
  EXPECT_TRUE(fs::exists(dir_ / "out" / "report.json"));

  // SIGKILL the worker mid-job: the worker on the other host finishes it.
  const std::string second = submit(b.grpc(), 60000);
  ASSERT_TRUE(ends(second, a.grpc(), "RUNNING", 30));
  w1->process().signal(SIGKILL);
  w1->process().wait(10);
  test::Worker w2(url, dir_ / "w2.log", hosts_->exec("w2"));
  EXPECT_TRUE(ends(second, a.grpc(), "SUCCEEDED", 120)) << state(second, a.grpc()) << "\n" << w2.log();

  // Cancel on B reaches the job running on w2.
  const std::string third = submit(a.grpc(), 500000);
  ASSERT_TRUE(ends(third, b.grpc(), "RUNNING", 30));
  auto [cc, cout_] = cli("jobs cancel " + third + " --server " + b.grpc());
  EXPECT_EQ(cc, 0) << cout_;
  EXPECT_TRUE(ends(third, a.grpc(), "CANCELLED", 20)) << state(third, a.grpc());

  // Restart Redis (AOF): every job is still there, and new work runs.
  redis->restart();
  EXPECT_TRUE(ends(first, b.grpc(), "SUCCEEDED", 20));
  EXPECT_EQ(state(second, b.grpc()), "SUCCEEDED");
  EXPECT_EQ(state(third, b.grpc()), "CANCELLED");
  const std::string fourth = submit(b.grpc(), 3000);
  EXPECT_TRUE(ends(fourth, a.grpc(), "SUCCEEDED", 60));
}

}  // namespace
}  // namespace volseg
