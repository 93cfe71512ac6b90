// The automatic TetGen timeout counts the child's CPU time: a child that is
// held back (as a loaded machine holds it back) outlives a CPU timeout and
// delivers, while a wall-time timeout (an explicit timeout_s) stops it.
#include <dirent.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <fstream>
#include <iterator>
#include <string>
#include <thread>

#include "detail/tetgen_runner.h"
#include "volseg/fixtures.h"

namespace volseg {
namespace {

// The parent pid in /proc/PID/stat (field 4, after the command's ')').
pid_t parent_of(const std::string& pid) {
  std::ifstream in("/proc/" + pid + "/stat");
  const std::string stat((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const size_t close = stat.rfind(')');
  if (close == std::string::npos) return -1;
  char state = 0;
  int ppid = -1;
  if (std::sscanf(stat.c_str() + close + 1, " %c %d", &state, &ppid) != 2) return -1;
  return ppid;
}

pid_t first_child() {
  DIR* d = ::opendir("/proc");
  pid_t found = -1;
  while (dirent* e = d ? ::readdir(d) : nullptr) {
    const std::string name = e->d_name;
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    if (parent_of(name) == ::getpid()) {
      found = static_cast<pid_t>(std::stol(name));
      break;
    }
  }
  if (d) ::closedir(d);
  return found;
}

// Stops this process's TetGen child as soon as it appears, for `hold`.
class Holder {
 public:
  explicit Holder(std::chrono::milliseconds hold)
      : thread_([this, hold] {
          const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(10);
          pid_t pid = -1;
          while ((pid = first_child()) < 0 && std::chrono::steady_clock::now() < give_up) {
          }
          if (pid < 0 || ::kill(pid, SIGSTOP) != 0) return;
          held = true;
          std::this_thread::sleep_for(hold);
          ::kill(pid, SIGCONT);
        }) {}
  ~Holder() { thread_.join(); }
  std::atomic<bool> held{false};

 private:
  std::thread thread_;
};

detail::TetgenRequest request(bool on_cpu) {
  detail::TetgenRequest req;
  // ~15k tets, 0.2-0.3 s of CPU on the sphere fixture (0.7 s of wall time on a
  // loaded machine): far below every timeout here, so that only the hold decides.
  req.switches = "pq1.4a20zQ";
  req.timeout_s = 1.5;
  req.timeout_on_cpu = on_cpu;
  return req;
}

// TetGen on the sphere fixture, its child held back 3 s; `held` says whether
// the holder caught it (else the test proves nothing).
Result<detail::TetgenOutput> run_held_back(const detail::TetgenRequest& req, bool& held) {
  const TriMesh sphere = fixtures::sphere_with_cap().mesh;
  Context ctx;
  Holder holder(std::chrono::milliseconds(3000));
  auto out = detail::run_tetgen_raw(sphere, req, ctx);
  held = holder.held;
  return out;
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// The timeout is 2 s here, so that its wall backstop (4 x, 8 s) leaves 5 s for
// the child's own run after the 3 s hold, even on a loaded machine.
TEST(TetgenTimeout, CpuTimeoutOutlivesAHeldBackChild) {
  const auto t0 = std::chrono::steady_clock::now();
  detail::TetgenRequest req = request(/*on_cpu=*/true);
  req.timeout_s = 2.0;
  bool held = false;
  const auto out = run_held_back(req, held);
  ASSERT_TRUE(held) << "the child was never caught: the test proves nothing";
  ASSERT_TRUE(out.ok()) << out.error().to_string();
  EXPECT_GT(out->tets.size() / 4, 1000u);
  EXPECT_GT(seconds_since(t0), 3.0);  // it did run past the timeout in wall time
}

TEST(TetgenTimeout, WallTimeoutStopsAHeldBackChild) {
  bool held = false;
  const auto out = run_held_back(request(/*on_cpu=*/false), held);
  ASSERT_TRUE(held) << "the child was never caught: the test proves nothing";
  ASSERT_FALSE(out.ok());
  EXPECT_EQ(out.error().code, ErrorCode::kTetrahedralizationFailed);
  EXPECT_NE(out.error().message.find("timeout of 1.5"), std::string::npos) << out.error().message;
  EXPECT_TRUE(detail::retry_may_help(out.error()));
}

// Held back for longer than 4 x the timeout, a CPU timeout stops it too: a
// child that never runs again must not hang the job.
TEST(TetgenTimeout, CpuTimeoutHasAWallBackstop) {
  detail::TetgenRequest req = request(/*on_cpu=*/true);
  req.timeout_s = 0.5;
  bool held = false;
  const auto out = run_held_back(req, held);
  ASSERT_TRUE(held) << "the child was never caught: the test proves nothing";
  ASSERT_FALSE(out.ok());
  EXPECT_NE(out.error().message.find("wall time"), std::string::npos) << out.error().message;
}

}  // namespace
}  // namespace volseg
