// Service overhead: the same job through volseg-server (`volseg submit`)
// versus the local CLI (`volseg segment`), both as processes on this
// machine, measured in the same iteration so the ratio survives a noisy
// machine; and throughput of many small jobs with the worker pool full.
//
//   build-release/server/volseg_service_bench --benchmark_filter=Overhead
//
// Counters: local_s, server_s, ratio (goal <= 1.05 at 300k tets), jobs_per_s.
#include <benchmark/benchmark.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "volseg/fixtures.h"
#include "volseg/io.h"

namespace {

namespace fs = std::filesystem;

double run_seconds(const std::string& cmd) {
  const auto t0 = std::chrono::steady_clock::now();
  const int rc = std::system(cmd.c_str());
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return rc == 0 ? s : -1;
}

// One volseg-server for the whole run, on a free port.
class ServerProcess {
 public:
  explicit ServerProcess(unsigned workers) {
    const std::string cmd = std::string(VOLSEG_SERVER_PATH) + " --listen 127.0.0.1:0 --log-level warn --workers " +
                            std::to_string(workers) + " --queue-size 256 & echo $!";
    pipe_ = popen(cmd.c_str(), "r");
    char line[256] = {0};
    if (pipe_ && std::fgets(line, sizeof line, pipe_)) pid_ = std::atoi(line);
    if (pipe_ && std::fgets(line, sizeof line, pipe_)) {
      std::string l(line);
      address_ = l.substr(l.rfind(' ') + 1);
      while (!address_.empty() && (address_.back() == '\n' || address_.back() == '\r')) address_.pop_back();
    }
  }
  ~ServerProcess() {
    if (pid_ > 0) kill(pid_, SIGTERM);
    if (pipe_) pclose(pipe_);
  }
  const std::string& address() const { return address_; }

 private:
  FILE* pipe_ = nullptr;
  pid_t pid_ = 0;
  std::string address_;
};

fs::path workdir() {
  static const fs::path d = [] {
    fs::path p = fs::temp_directory_path() / "volseg-service-bench";
    fs::remove_all(p);
    fs::create_directories(p);
    return p;
  }();
  return d;
}

// The sphere with a cap as Draco: `submit` sends it as it is, so both sides segment the same bytes.
fs::path input(int subdivisions) {
  const fs::path f = workdir() / ("sphere" + std::to_string(subdivisions) + ".drc");
  if (!fs::exists(f)) (void)volseg::write_mesh(f, volseg::fixtures::sphere_with_cap(25, subdivisions));
  return f;
}

void BM_ServiceOverhead(benchmark::State& state) {
  static ServerProcess server(1);
  if (server.address().empty()) return state.SkipWithError("volseg-server did not start");
  const std::string in = input(4).string();
  const std::string opts = " -q --target-tets " + std::to_string(state.range(0));
  double local = 0, remote = 0;
  for (auto _ : state) {
    const double l = run_seconds(std::string(VOLSEG_CLI_PATH) + " segment " + in + " -o " +
                                 (workdir() / "local").string() + opts);
    const double r = run_seconds(std::string(VOLSEG_CLI_PATH) + " submit " + in + " --server " +
                                 server.address() + " -o " + (workdir() / "remote").string() + opts);
    if (l < 0 || r < 0) return state.SkipWithError("a run failed");
    local += l;
    remote += r;
  }
  state.counters["local_s"] = local / static_cast<double>(state.iterations());
  state.counters["server_s"] = remote / static_cast<double>(state.iterations());
  state.counters["ratio"] = remote / local;
}
BENCHMARK(BM_ServiceOverhead)->Arg(30000)->Arg(300000)->Unit(benchmark::kSecond)->Iterations(1);

// Many small jobs from as many clients, one worker per core.
void BM_SmallJobThroughput(benchmark::State& state) {
  const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
  static ServerProcess server(cores);
  if (server.address().empty()) return state.SkipWithError("volseg-server did not start");
  const int jobs = static_cast<int>(state.range(0));
  const std::string in = input(3).string();
  double seconds = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<std::thread> clients;
    std::atomic<int> failed{0};
    for (int j = 0; j < jobs; ++j)
      clients.emplace_back([&, j] {
        const std::string out = (workdir() / ("tp-" + std::to_string(j))).string();
        if (run_seconds(std::string(VOLSEG_CLI_PATH) + " submit " + in + " --server " + server.address() +
                        " -o " + out + " -q --target-tets 3000") < 0)
          failed++;
      });
    for (auto& t : clients) t.join();
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (failed) return state.SkipWithError("a job failed");
  }
  state.counters["jobs_per_s"] = jobs * static_cast<double>(state.iterations()) / seconds;
}
BENCHMARK(BM_SmallJobThroughput)->Arg(32)->Unit(benchmark::kSecond)->Iterations(1);

}  // namespace

BENCHMARK_MAIN();
