// End to end: a real volseg-server process on 127.0.0.1 (port 0, the printed
// port), driven by the `volseg` command line and the client library.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>
#include <utility>

#include "grpc_health.h"
#include "server_process.h"
#include "service_client.h"
#include "test_support.h"
#include "volseg/fixtures.h"
#include "volseg/io.h"
#include "volseg/pipeline.h"

extern char** environ;

// LeakSanitizer (asan preset): reading assembly.3mf leaks 36 small blocks
// inside libzip, below lib3mf and the core's 3MF reader, not in the service.
extern "C" const char* __lsan_default_suppressions() { return "leak:libzip.so\n"; }

namespace volseg {
namespace {

using namespace std::chrono_literals;
using nlohmann::json;
namespace fs = std::filesystem;

class Server {
 public:
  // dir: the test's directory (test::temp_dir() empties it on every call).
  Server(std::vector<std::string> flags, fs::path dir) : dir_(std::move(dir)) {
    std::vector<std::string> argv = {VOLSEG_SERVER_PATH, "--listen", "127.0.0.1:0"};
    argv.insert(argv.end(), flags.begin(), flags.end());
    process_ = std::make_unique<Process>(argv, dir_ / "server.log");
    const std::string line = process_->read_line(20);
    const std::string prefix = "volseg-server listening on ";
    EXPECT_EQ(line.rfind(prefix, 0), 0u) << line << "\n" << process_->stderr_text();
    if (line.rfind(prefix, 0) == 0) address_ = line.substr(prefix.size());
  }
  const std::string& address() const { return address_; }
  Process& process() { return *process_; }
  std::string log() const { return process_->stderr_text(); }

 private:
  fs::path dir_;
  std::unique_ptr<Process> process_;
  std::string address_;
};

// A Draco file of the sphere with a cap (5,120 faces): `volseg submit` sends a
// .drc as it is, so local and remote runs see the same bytes.
fs::path sample_drc(const fs::path& dir, int subdivisions = 4) {
  const fs::path f = dir / ("sphere" + std::to_string(subdivisions) + ".drc");
  EXPECT_TRUE(write_mesh(f, fixtures::sphere_with_cap(25, subdivisions)).ok());
  return f;
}

using test::health_status;

double rel(double a, double b) { return std::abs(a - b) / std::max(std::abs(b), 1e-300); }

TEST(ServiceE2E, ServerHelpNamesEveryFlag) {
  const fs::path dir = test::temp_dir();
  Process p({VOLSEG_SERVER_PATH, "--help"}, dir / "err.txt");
  const std::string help = p.read_all(10);
  EXPECT_EQ(p.wait(10), 0);
  for (const char* flag : {"--listen", "--workers", "--queue-size", "--max-upload-mb", "--max-faces",
                           "--max-tets", "--max-streams", "--retention-s", "--retention-mb",
                           "--auth-token-file", "--tls-cert", "--tls-key", "--shutdown-mode",
                           "--log-level", "--log-json"})
    EXPECT_NE(help.find(flag), std::string::npos) << flag;
  Process bad({VOLSEG_SERVER_PATH, "--workers", "many"}, dir / "err2.txt");
  EXPECT_EQ(bad.wait(10), 2);
}

// The part meshes of an OUTDIR, by file name.
std::map<std::string, AttributedMesh> part_meshes(const fs::path& dir) {
  std::map<std::string, AttributedMesh> out;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("part-", 0) != 0 || e.path().extension() == ".mtl") continue;
    auto m = read_mesh(e.path());
    EXPECT_TRUE(m.ok()) << name;
    if (m.ok()) out[name] = std::move(m.value());
  }
  return out;
}

// (input file, part format). A .drc is uploaded as it is, an OBJ as lossless PLY.
class SameOutdir : public ::testing::TestWithParam<std::pair<const char*, const char*>> {};

TEST_P(SameOutdir, SubmitWritesWhatLocalSegmentWrites) {
  const fs::path dir = test::temp_dir();
  Server server({"--workers", "2"}, dir);
  const std::string kind = GetParam().first, format = GetParam().second;
  fs::path input = sample_drc(dir);
  if (kind == "obj") {
    input = dir / "sphere.obj";  // with its .mtl
    ASSERT_TRUE(write_mesh(input, fixtures::sphere_with_cap(25, 4)).ok());
  }
  // The OBJ case also sends smoothing and extraction options over the wire.
  const std::string opts = " --target-tets 8000 --seed 3 --format " + format +
                           (kind == "obj" ? " --smoothing fairing --min-thickness 0.8 --max-splits 4 --thin-walls off"
                                           " --min-edge 0.003 --flips off"
                                         : "");
  CliRun local = volseg_cli("segment " + input.string() + " -o " + (dir / "local").string() + opts);
  ASSERT_EQ(local.code, 0) << local.err;
  CliRun remote = volseg_cli("submit " + input.string() + " --server " + server.address() + " -o " +
                          (dir / "remote").string() + opts);
  ASSERT_EQ(remote.code, 0) << remote.err;

  // The same files.
  std::set<std::string> lf, rf;
  for (const auto& e : fs::directory_iterator(dir / "local")) lf.insert(e.path().filename().string());
  for (const auto& e : fs::directory_iterator(dir / "remote")) rf.insert(e.path().filename().string());
  EXPECT_EQ(lf, rf);
  EXPECT_TRUE(rf.count("assembly.3mf") && rf.count("report.json"));

  // The same report, but for timings and memory.
  json lj = json::parse(slurp(dir / "local" / "report.json"));
  json rj = json::parse(slurp(dir / "remote" / "report.json"));
  EXPECT_EQ(lj["tets"], rj["tets"]);
  EXPECT_EQ(lj["input"], rj["input"]);
  EXPECT_EQ(lj["parameters"], rj["parameters"]);
  EXPECT_EQ(lj["quality"]["verified"], rj["quality"]["verified"]);
  ASSERT_EQ(lj["parts"].size(), rj["parts"].size());
  ASSERT_GE(lj["parts"].size(), 2u);
  for (size_t i = 0; i < lj["parts"].size(); ++i) {
    const json& a = lj["parts"][i];
    const json& b = rj["parts"][i];
    for (const char* k : {"index", "label", "label_name", "file", "faces", "vertices"}) EXPECT_EQ(a[k], b[k]) << k;
    EXPECT_LT(rel(b["volume_mm3"].get<double>(), a["volume_mm3"].get<double>()), 1e-9);
  }
  EXPECT_EQ(lj["interfaces"], rj["interfaces"]);

  // The same part meshes: face counts, and volumes within 1e-9.
  auto lm = part_meshes(dir / "local");
  auto rm = part_meshes(dir / "remote");
  ASSERT_EQ(lm.size(), lj["parts"].size());
  ASSERT_EQ(rm.size(), lm.size());
  for (const auto& [name, m] : lm) {
    const AttributedMesh& r = rm.at(name);
    EXPECT_EQ(r.mesh.num_faces(), m.mesh.num_faces()) << name;
    EXPECT_LT(rel(signed_volume(r.mesh), signed_volume(m.mesh)), 1e-9) << name;
    EXPECT_EQ(r.palette.entries.size(), m.palette.entries.size()) << name;
  }
  auto la = read_3mf_objects(dir / "local" / "assembly.3mf");
  auto ra = read_3mf_objects(dir / "remote" / "assembly.3mf");
  ASSERT_TRUE(la.ok() && ra.ok());
  ASSERT_EQ(la->size(), ra->size());
  for (size_t i = 0; i < la->size(); ++i) {
    EXPECT_EQ((*la)[i].name, (*ra)[i].name);
    EXPECT_EQ((*la)[i].mesh.mesh.num_faces(), (*ra)[i].mesh.mesh.num_faces());
    EXPECT_LT(rel(signed_volume((*ra)[i].mesh.mesh), signed_volume((*la)[i].mesh.mesh)), 1e-9);
  }
  // The same summary, but for the time and the directory on its first line.
  auto summary = [](const std::string& s) {
    const auto nl = s.find('\n');
    return s.substr(0, s.find(" in ")) + (nl == std::string::npos ? "" : s.substr(nl));
  };
  EXPECT_EQ(summary(local.out), summary(remote.out));
  EXPECT_NE(remote.out.find(" parts from "), std::string::npos) << remote.out;
}

// Float32 part formats (STL, 3MF, Draco) carry the same coordinates either way.
INSTANTIATE_TEST_SUITE_P(InputsAndFormats, SameOutdir,
                         ::testing::Values(std::pair{"drc", "stl"}, std::pair{"drc", "3mf"},
                                           std::pair{"drc", "drc"}, std::pair{"obj", "stl"}),
                         [](const auto& p) { return std::string(p.param.first) + "_to_" + p.param.second; });

TEST(ServiceE2E, BadInputsGetTheirStatusAndTheServerKeepsServing) {
  const fs::path dir = test::temp_dir();
  Server server({"--workers", "1", "--max-upload-mb", "1"}, dir);
  const std::string to = " --server " + server.address() + " -o " + (dir / "out").string();

  std::string bytes = slurp(sample_drc(dir, 3));
  for (size_t i = 16; i < bytes.size(); i += 5) bytes[i] = static_cast<char>(bytes[i] ^ 0x33);
  std::ofstream(dir / "corrupt.drc", std::ios::binary) << bytes;
  CliRun r = volseg_cli("submit " + (dir / "corrupt.drc").string() + to);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("INVALID_ARGUMENT: PARSE_ERROR"), std::string::npos) << r.err;

  AttributedMesh open = fixtures::sphere_with_cap(25, 3);
  open.mesh.triangles.resize(open.mesh.triangles.size() - 3);
  open.mesh.face_labels.resize(open.mesh.triangles.size());
  ASSERT_TRUE(write_mesh(dir / "open.ply", open).ok());
  for (const char* upload : {"ply", "drc"}) {
    r = volseg_cli("submit " + (dir / "open.ply").string() + to + " --upload-format " + upload);
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find("INVALID_ARGUMENT: OPEN_BOUNDARY"), std::string::npos) << upload << ": " << r.err;
  }

  std::ofstream(dir / "big.drc", std::ios::binary) << "DRACO" + std::string(3 << 20, '\x07');
  r = volseg_cli("submit " + (dir / "big.drc").string() + to);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("UPLOAD_TOO_LARGE"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--max-upload-mb 1"), std::string::npos) << r.err;

  r = volseg_cli("jobs list --server " + server.address());
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("no jobs"), std::string::npos) << r.out;
  r = volseg_cli("submit " + sample_drc(dir, 3).string() + to + " --target-tets 3000 -q");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir / "out" / "report.json"));
}

// `volseg submit --allow-single-label` and `--repair` reach the server's
// validation: a one-label mesh is refused without the flag and segmented as
// one part with it; a mesh with a zero-area face is repaired only on request.
TEST(ServiceE2E, SubmitPassesSingleLabelAndRepairToTheServer) {
  const fs::path dir = test::temp_dir();
  Server server({"--workers", "1"}, dir);
  const std::string at = " --server " + server.address() + " --target-tets 3000 -q -o ";
  AttributedMesh one = fixtures::sphere_with_cap(25, 3);
  std::fill(one.mesh.face_labels.begin(), one.mesh.face_labels.end(), one.mesh.face_labels.front());
  ASSERT_TRUE(write_mesh(dir / "one.ply", one).ok());
  CliRun r = volseg_cli("submit " + (dir / "one.ply").string() + at + (dir / "a").string());
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("SINGLE_LABEL"), std::string::npos) << r.err;
  r = volseg_cli("submit " + (dir / "one.ply").string() + at + (dir / "b").string() + " --allow-single-label");
  EXPECT_EQ(r.code, 0) << r.err;
  size_t parts = 0;
  for (const auto& e : fs::directory_iterator(dir / "b")) parts += e.path().filename().string().rfind("part-", 0) == 0;
  EXPECT_EQ(parts, 1u);

  // One extra face with a repeated corner (zero area): refused, the message
  // suggests --repair, and --repair drops it.
  AttributedMesh bad = fixtures::sphere_with_cap(25, 3);
  TriMesh& m = bad.mesh;
  const auto t = m.triangles[0];
  m.triangles.push_back({t[0], t[1], t[1]});
  m.face_labels.push_back(m.face_labels[0]);
  ASSERT_TRUE(write_mesh(dir / "bad.ply", bad).ok());
  r = volseg_cli("submit " + (dir / "bad.ply").string() + at + (dir / "c").string());
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("--repair"), std::string::npos) << r.err;
  r = volseg_cli("submit " + (dir / "bad.ply").string() + at + (dir / "d").string() + " --repair");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir / "d" / "report.json"));
}

// A process's state letter and parent from /proc/<pid>/stat (state 0 when it
// is gone); the command name may hold spaces and parentheses, so parse after
// its last ')'.
std::pair<char, pid_t> proc_state(const std::string& pid) {
  std::ifstream stat("/proc/" + pid + "/stat");
  std::string line;
  if (!std::getline(stat, line)) return {0, 0};
  const auto close = line.rfind(')');
  if (close == std::string::npos) return {0, 0};
  std::istringstream rest(line.substr(close + 2));
  char state = 0;
  pid_t ppid = 0;
  rest >> state >> ppid;
  return {state, ppid};
}
std::vector<pid_t> children_of(pid_t parent) {
  std::vector<pid_t> out;
  for (const auto& e : fs::directory_iterator("/proc")) {
    const std::string name = e.path().filename().string();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    if (proc_state(name).second == parent) out.push_back(static_cast<pid_t>(std::stol(name)));
  }
  return out;
}
// The children of `parent` once it has some (or none after 10 s).
std::vector<pid_t> wait_for_children(pid_t parent) {
  std::vector<pid_t> kids;
  for (int i = 0; i < 1000 && kids.empty(); ++i) {
    kids = children_of(parent);
    if (kids.empty()) std::this_thread::sleep_for(10ms);
  }
  return kids;
}
// Still running: a zombie waiting for init to reap it does not count.
bool still_running(pid_t pid) {
  const char state = proc_state(std::to_string(pid)).first;
  return state != 0 && state != 'Z' && state != 'X';
}

// A server killed outright (SIGKILL: no shutdown code runs) while TetGen
// runs in its forked child must not leave that child behind.
TEST(ServiceE2E, KilledServerLeavesNoTetGenChild) {
  const fs::path dir = test::temp_dir();
  Server server({"--workers", "1"}, dir);
  const std::string at = " --server " + server.address();
  CliRun a = volseg_cli("submit " + sample_drc(dir, 5).string() + at + " --detach --target-tets 2000000");
  ASSERT_EQ(a.code, 0) << a.err;
  const std::vector<pid_t> kids = wait_for_children(server.process().pid());
  ASSERT_FALSE(kids.empty()) << "the job's TetGen child never started";
  server.process().signal(SIGKILL);
  EXPECT_EQ(server.process().wait(10), -SIGKILL);
  bool gone = false;
  for (int i = 0; i < 500 && !gone; ++i) {
    gone = true;
    for (pid_t k : kids) gone = gone && !still_running(k);
    if (!gone) std::this_thread::sleep_for(10ms);
  }
  EXPECT_TRUE(gone) << "a forked TetGen child outlived its killed server";
  for (pid_t k : kids)
    if (still_running(k)) kill(k, SIGKILL);
}

TEST(ServiceE2E, FullQueueAnswersResourceExhausted) {
  const fs::path dir = test::temp_dir();
  Server server({"--workers", "1", "--queue-size", "1"}, dir);
  const std::string at = " --server " + server.address();
  CliRun a = volseg_cli("submit " + sample_drc(dir, 4).string() + at + " --detach --target-tets 300000");
  ASSERT_EQ(a.code, 0) << a.err;
  const std::string running = a.out.substr(0, a.out.find('\n'));
  for (int i = 0; i < 500 && volseg_cli("jobs get " + running + at).out.find("RUNNING") == std::string::npos; ++i)
    std::this_thread::sleep_for(10ms);
  CliRun b = volseg_cli("submit " + sample_drc(dir, 3).string() + at + " --detach");
  ASSERT_EQ(b.code, 0) << b.err;
  CliRun c = volseg_cli("submit " + sample_drc(dir, 3).string() + at + " --detach");
  EXPECT_EQ(c.code, 1);
  EXPECT_NE(c.err.find("RESOURCE_EXHAUSTED"), std::string::npos) << c.err;
  EXPECT_NE(c.err.find("--queue-size"), std::string::npos) << c.err;
  CliRun cancel = volseg_cli("jobs cancel " + running + at);
  EXPECT_EQ(cancel.code, 0) << cancel.err;
  CliRun watch = volseg_cli("jobs watch " + running + at + " -q");
  EXPECT_EQ(watch.code, 1);
  EXPECT_NE(watch.out.find("CANCELLED"), std::string::npos) << watch.out;
}

TEST(ServiceE2E, EightClientsAtOnceAllGetCorrectResults) {
  Server server({"--workers", "2", "--queue-size", "16"}, test::temp_dir());
  const std::string draco = [] {
    auto b = write_mesh_to_memory(fixtures::sphere_with_cap(25, 3), MeshFormat::kDraco);
    return b.value();
  }();
  // Two option sets, each checked against the core run in this process.
  struct Reference {
    std::vector<uint64_t> faces;
    std::vector<double> volumes;
  };
  std::vector<Reference> refs(2);
  for (int k = 0; k < 2; ++k) {
    SegmentOptions o;
    o.discretize.target_tets = 3000;
    o.seed = static_cast<uint64_t>(k + 1);
    Context ctx;
    auto seg = segment(read_mesh_from_memory(draco, MeshFormat::kDraco).value(), o, ctx);
    ASSERT_TRUE(seg.ok());
    for (const auto& p : seg->parts.parts) {
      refs[k].faces.push_back(p.mesh.num_faces());
      refs[k].volumes.push_back(p.volume_mm3);
    }
  }
  std::vector<std::string> failures(8);
  std::atomic<int> retried_jobs{0};
  std::vector<std::thread> clients;
  for (int c = 0; c < 8; ++c) {
    clients.emplace_back([&, c] {
      client::ConnectOptions co;
      co.server = server.address();
      client::ServiceClient cl(co);
      v1::JobHeader h;
      h.mutable_options()->mutable_discretize()->set_target_tets(3000);
      h.mutable_options()->set_seed(static_cast<uint64_t>(c % 2 + 1));
      h.set_client_label("client-" + std::to_string(c));
      v1::Job job;
      grpc::Status s = cl.submit(h, draco, &job);
      if (!s.ok()) return void(failures[c] = client::describe(s));
      v1::JobEvent last;
      s = cl.watch(job.id(), [&](const v1::JobEvent& e) {
        last = e;
        return true;
      });
      if (!s.ok() || last.state() != v1::SUCCEEDED) return void(failures[c] = "watch: " + client::describe(s));
      std::vector<std::string> parts;
      s = cl.fetch_parts(job.id(), last.result(), &parts);
      if (!s.ok()) return void(failures[c] = "fetch: " + client::describe(s));
      const Reference& ref = refs[c % 2];
      if (parts.size() != ref.faces.size()) return void(failures[c] = "part count");
      // The core retries a TetGen run that passes its automatic timeout with
      // another size bound, which makes other tets (seen under ASan with eight
      // jobs on two cores). Such a job must still partition the same solid.
      bool retried = false;
      for (const auto& w : last.result().warnings()) retried = retried || w.find("TetGen did not finish") != std::string::npos;
      double sum = 0, ref_sum = 0;
      for (size_t i = 0; i < parts.size(); ++i) {
        auto m = read_mesh_from_memory(parts[i], MeshFormat::kDraco);
        if (!m.ok() || !test::topology(m->mesh).closed_manifold_oriented())
          return void(failures[c] = "part " + std::to_string(i) + " is not a closed oriented mesh");
        const double v = last.result().parts(static_cast<int>(i)).volume_mm3();
        sum += v;
        ref_sum += ref.volumes[i];
        if (retried) continue;
        if (m->mesh.num_faces() != ref.faces[i])
          return void(failures[c] = "part " + std::to_string(i) + " has " + std::to_string(m->mesh.num_faces()) +
                                    " faces, locally " + std::to_string(ref.faces[i]));
        if (rel(v, ref.volumes[i]) > 1e-9) return void(failures[c] = "volume of part " + std::to_string(i));
      }
      if (rel(sum, ref_sum) > 1e-9) return void(failures[c] = "the parts' volumes do not add up to the solid's");
      if (retried) retried_jobs++;
    });
  }
  for (auto& t : clients) t.join();
  for (int c = 0; c < 8; ++c) EXPECT_EQ(failures[c], "") << "client " << c;
  RecordProperty("tetgen_retries", retried_jobs.load());
}

TEST(ServiceE2E, TokenIsRequiredWhenAuthIsOn) {
  const fs::path dir = test::temp_dir();
  std::ofstream(dir / "token") << "  tok-123456\n";
  std::ofstream(dir / "wrong") << "tok-654321\n";
  Server server({"--workers", "1", "--auth-token-file", (dir / "token").string()}, dir);
  const std::string at = " --server " + server.address();
  CliRun r = volseg_cli("jobs list" + at);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("UNAUTHENTICATED"), std::string::npos) << r.err;
  r = volseg_cli("jobs list" + at + " --auth-token-file " + (dir / "wrong").string());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("UNAUTHENTICATED"), std::string::npos) << r.err;
  r = volseg_cli("submit " + sample_drc(dir, 3).string() + at + " -o " + (dir / "out").string());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("UNAUTHENTICATED"), std::string::npos) << r.err;
  EXPECT_EQ(health_status(server.address()), 1);  // probes need no token
  r = volseg_cli("submit " + sample_drc(dir, 3).string() + at + " -q --target-tets 3000 -o " +
                 (dir / "out").string() + " --auth-token-file " + (dir / "token").string());
  EXPECT_EQ(r.code, 0) << r.err;
}

TEST(ServiceE2E, TlsWithTheServersCertificate) {
  const fs::path dir = test::temp_dir();
  const std::string gen = "openssl req -x509 -newkey rsa:2048 -nodes -days 2 -subj /CN=localhost "
                          "-addext subjectAltName=IP:127.0.0.1,DNS:localhost -keyout " +
                          (dir / "key.pem").string() + " -out " + (dir / "cert.pem").string() +
                          " >/dev/null 2>&1";
  if (std::system(gen.c_str()) != 0) GTEST_SKIP() << "no openssl command to make a certificate";
  Server server({"--workers", "1", "--tls-cert", (dir / "cert.pem").string(), "--tls-key",
                 (dir / "key.pem").string()}, dir);
  const std::string at = " --server " + server.address();
  CliRun r = volseg_cli("jobs list" + at + " --tls-ca " + (dir / "cert.pem").string());
  EXPECT_EQ(r.code, 0) << r.err;
  r = volseg_cli("submit " + sample_drc(dir, 3).string() + at + " -q --target-tets 3000 -o " +
                 (dir / "out").string() + " --tls-ca " + (dir / "cert.pem").string());
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir / "out" / "assembly.3mf"));
  r = volseg_cli("jobs list" + at);  // plaintext to a TLS port
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("UNAVAILABLE"), std::string::npos) << r.err;
}

TEST(ServiceE2E, HealthIsServing) {
  Server server({"--workers", "1"}, test::temp_dir());
  EXPECT_EQ(health_status(server.address()), 1);
}

// `volseg health` (the image's HEALTHCHECK): 0 only on SERVING, never a hang.
TEST(ServiceE2E, HealthCommandExitsZeroOnlyWhenServing) {
  const fs::path dir = test::temp_dir();
  std::string address;
  {
    Server server({"--workers", "1"}, dir);
    address = server.address();
    const std::string at = " --server " + address;
    CliRun r = volseg_cli("health" + at);
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(r.out, address + ": SERVING\n");
    r = volseg_cli("health -q --service volseg.v1.Segmentation" + at);
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(r.out, "");
    r = volseg_cli("health --service no.such.Service" + at);
    EXPECT_EQ(r.code, 1);
    EXPECT_NE(r.err.find("NOT_FOUND"), std::string::npos) << r.err;
    // Without --server the address comes from VOLSEG_SERVER (the image sets it).
    setenv("VOLSEG_SERVER", address.c_str(), 1);
    r = volseg_cli("health");
    unsetenv("VOLSEG_SERVER");
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(r.out, address + ": SERVING\n");
  }
  // The server is gone: a prompt failure that says why, not the 5 s timeout.
  const auto start = std::chrono::steady_clock::now();
  CliRun r = volseg_cli("health --server " + address);
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(r.out, "");
  EXPECT_NE(r.err.find("no health answer from " + address), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("UNAVAILABLE"), std::string::npos) << r.err;
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), 4.0);
  r = volseg_cli("health --server " + address + " --timeout 0");
  EXPECT_EQ(r.code, 2) << r.err;
}

// While SIGTERM drains running jobs the server still answers, NOT_SERVING, so
// readiness probes take it out of load balancing before it goes away.
TEST(ServiceE2E, HealthCommandFailsWhileTheServerDrains) {
  const fs::path dir = test::temp_dir();
  Server server({"--workers", "1"}, dir);
  const std::string at = " --server " + server.address();
  CliRun s = volseg_cli("submit " + sample_drc(dir, 4).string() + at + " --detach --target-tets 300000");
  ASSERT_EQ(s.code, 0) << s.err;
  const std::string id = s.out.substr(0, s.out.find('\n'));
  for (int i = 0; i < 500 && volseg_cli("jobs get " + id + at).out.find("RUNNING") == std::string::npos; ++i)
    std::this_thread::sleep_for(10ms);
  EXPECT_EQ(volseg_cli("health -q" + at).code, 0);
  server.process().signal(SIGTERM);
  CliRun r;
  for (int i = 0; i < 100; ++i) {  // the signal is handled on the server's own thread
    r = volseg_cli("health" + at);
    if (r.code != 0) break;
    std::this_thread::sleep_for(20ms);
  }
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("is NOT_SERVING"), std::string::npos) << r.err;
  server.process().signal(SIGTERM);  // a second signal cancels the running job
  EXPECT_EQ(server.process().wait(30), 0);
}

TEST(ServiceE2E, JobsCommandsAndLogsWithTheJobId) {
  const fs::path dir = test::temp_dir();
  Server server({"--workers", "1", "--log-json"}, dir);
  const std::string at = " --server " + server.address();
  CliRun s = volseg_cli("submit " + sample_drc(dir, 3).string() + at + " --detach --target-tets 3000 --label e2e");
  ASSERT_EQ(s.code, 0) << s.err;
  const std::string id = s.out.substr(0, s.out.find('\n'));
  CliRun w = volseg_cli("jobs watch " + id + at + " -q");
  EXPECT_EQ(w.code, 0) << w.err;
  EXPECT_NE(w.out.find("SUCCEEDED"), std::string::npos);
  CliRun g = volseg_cli("jobs get " + id + at + " --json");
  ASSERT_EQ(g.code, 0) << g.err;
  json j = json::parse(g.out);
  EXPECT_EQ(j["state"], "SUCCEEDED");
  EXPECT_EQ(j["client_label"], "e2e");
  EXPECT_TRUE(j["result"]["verified"].get<bool>());
  CliRun l = volseg_cli("jobs list" + at + " --state SUCCEEDED --json");
  ASSERT_EQ(l.code, 0) << l.err;
  json list = json::parse(l.out);
  ASSERT_EQ(list.size(), 1u);
  EXPECT_EQ(list[0]["id"], id);
  EXPECT_FALSE(list[0].contains("result"));
  CliRun none = volseg_cli("jobs list" + at + " --state RUNNING");
  EXPECT_NE(none.out.find("no jobs"), std::string::npos);
  // Fetch again, in another format: the files and the report follow it.
  CliRun f = volseg_cli("jobs fetch " + id + at + " -o " + (dir / "ply").string() + " --format ply -q");
  ASSERT_EQ(f.code, 0) << f.err;
  json report = json::parse(slurp(dir / "ply" / "report.json"));
  for (const auto& p : report["parts"]) {
    const std::string file = p["file"];
    EXPECT_EQ(fs::path(file).extension(), ".ply");
    auto m = read_mesh(dir / "ply" / file);
    ASSERT_TRUE(m.ok()) << file;
    EXPECT_EQ(m->mesh.num_faces(), p["faces"].get<size_t>());
  }
  CliRun c = volseg_cli("jobs cancel " + id + at);
  EXPECT_EQ(c.code, 0);
  EXPECT_NE(c.out.find("SUCCEEDED"), std::string::npos) << "cancelling a finished job changes nothing";
  CliRun missing = volseg_cli("jobs get j-000404-00000000" + at);
  EXPECT_EQ(missing.code, 1);
  EXPECT_NE(missing.err.find("NOT_FOUND"), std::string::npos);

  // Every log line is JSON; the job's events carry its id.
  std::set<std::string> events;
  std::istringstream lines(server.log());
  std::string line;
  while (std::getline(lines, line)) {
    json e = json::parse(line, nullptr, false);
    ASSERT_FALSE(e.is_discarded()) << line;
    EXPECT_TRUE(e.contains("ts") && e.contains("level") && e.contains("event")) << line;
    if (e.value("job_id", "") == id) events.insert(e["event"].get<std::string>());
  }
  for (const char* ev : {"job.accepted", "job.started", "job.succeeded"}) EXPECT_TRUE(events.count(ev)) << ev;
}

TEST(ServiceE2E, SigtermInFinishModeLetsTheRunningJobFinishAndExitsZero) {
  const fs::path dir = test::temp_dir();
  Server server({"--workers", "1", "--log-json"}, dir);
  const std::string at = " --server " + server.address();
  CliRun s = volseg_cli("submit " + sample_drc(dir, 4).string() + at + " --detach --target-tets 30000");
  ASSERT_EQ(s.code, 0) << s.err;
  const std::string id = s.out.substr(0, s.out.find('\n'));
  for (int i = 0; i < 500 && volseg_cli("jobs get " + id + at).out.find("RUNNING") == std::string::npos; ++i)
    std::this_thread::sleep_for(10ms);
  server.process().signal(SIGTERM);
  EXPECT_EQ(server.process().wait(60), 0);
  const std::string log = server.log();
  const auto done = log.find("\"job.succeeded\"");
  EXPECT_NE(done, std::string::npos) << log;
  EXPECT_LT(done, log.find("\"server.stopped\""));
  EXPECT_NE(log.find(id), std::string::npos);
}

TEST(ServiceE2E, SigtermInCancelModeStopsTheRunningJobAndExitsZero) {
  const fs::path dir = test::temp_dir();
  Server server({"--workers", "1", "--shutdown-mode", "cancel", "--log-json"}, dir);
  const std::string at = " --server " + server.address();
  CliRun s = volseg_cli("submit " + sample_drc(dir, 4).string() + at + " --detach --target-tets 300000");
  ASSERT_EQ(s.code, 0) << s.err;
  const std::string id = s.out.substr(0, s.out.find('\n'));
  for (int i = 0; i < 500 && volseg_cli("jobs get " + id + at).out.find("RUNNING") == std::string::npos; ++i)
    std::this_thread::sleep_for(10ms);
  const auto start = std::chrono::steady_clock::now();
  server.process().signal(SIGTERM);
  EXPECT_EQ(server.process().wait(30), 0);
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), 3.0);
  EXPECT_NE(server.log().find("\"job.cancelled\""), std::string::npos) << server.log();
}

TEST(ServiceE2E, InterruptingSubmitCancelsTheJob) {
  const fs::path dir = test::temp_dir();
  Server server({"--workers", "1"}, dir);
  Process client({VOLSEG_CLI_PATH, "submit", sample_drc(dir, 4).string(), "--server", server.address(), "-o",
                  (dir / "out").string(), "--target-tets", "300000"},
                 dir / "client.err");
  const std::string at = " --server " + server.address();
  std::string id;
  for (int i = 0; i < 500 && id.empty(); ++i) {
    CliRun l = volseg_cli("jobs list --json --state RUNNING" + at);
    json j = json::parse(l.out, nullptr, false);
    if (j.is_array() && !j.empty()) id = j[0]["id"];
    else std::this_thread::sleep_for(10ms);
  }
  ASSERT_FALSE(id.empty());
  client.signal(SIGINT);
  EXPECT_EQ(client.wait(10), 1);
  EXPECT_NE(client.stderr_text().find("CANCELLED"), std::string::npos) << client.stderr_text();
  CliRun g;
  for (int i = 0; i < 200; ++i) {
    g = volseg_cli("jobs get " + id + at);
    if (g.out.find("CANCELLED") != std::string::npos) break;
    std::this_thread::sleep_for(10ms);
  }
  EXPECT_NE(g.out.find("CANCELLED"), std::string::npos) << g.out;
}

}  // namespace
}  // namespace volseg

// ---- faults ------------------------------------------------------------------

namespace volseg {
namespace {

// The state of a job by `volseg jobs get --json` (empty when it cannot be read).
json job_json(const std::string& id, const std::string& at) {
  CliRun g = volseg_cli("jobs get " + id + at + " --json");
  return g.code == 0 ? json::parse(g.out, nullptr, false) : json();
}

// TetGen's child killed from outside (as the OOM killer would): the job fails
// with a message saying so, the worker and the server go on.
TEST(ServiceE2E, TetGenChildKilledFromOutsideFailsTheJobAndTheServerGoesOn) {
  const fs::path dir = test::temp_dir();
  Server server({"--workers", "1"}, dir);
  const std::string at = " --server " + server.address();
  CliRun a = volseg_cli("submit " + sample_drc(dir, 5).string() + at + " --detach --target-tets 2000000");
  ASSERT_EQ(a.code, 0) << a.err;
  const std::string id = a.out.substr(0, a.out.find('\n'));
  const std::vector<pid_t> kids = wait_for_children(server.process().pid());
  ASSERT_EQ(kids.size(), 1u) << "the job's TetGen child never started";
  ASSERT_EQ(kill(kids[0], SIGKILL), 0);
  json j;
  for (int i = 0; i < 600; ++i) {
    j = job_json(id, at);
    if (j.value("state", "") == "FAILED" || j.value("state", "") == "SUCCEEDED") break;
    std::this_thread::sleep_for(100ms);
  }
  ASSERT_EQ(j.value("state", ""), "FAILED") << j.dump() << server.log();
  EXPECT_EQ(j["error"].value("code", ""), "TETRAHEDRALIZATION_FAILED") << j.dump();
  EXPECT_NE(j["error"].value("message", "").find("killed by signal 9"), std::string::npos) << j.dump();
  // Not retried as if TetGen had hung: killed from outside is final.
  EXPECT_TRUE(children_of(server.process().pid()).empty());
  CliRun b = volseg_cli("submit " + sample_drc(dir, 3).string() + at + " --target-tets 3000 -q -o " +
                        (dir / "after").string());
  EXPECT_EQ(b.code, 0) << b.err;
  EXPECT_TRUE(fs::exists(dir / "after" / "report.json"));
}

// A small tmpfs mounted for the test (root and CAP_SYS_ADMIN needed), unmounted after.
class SmallTmpfs {
 public:
  SmallTmpfs(const fs::path& at, const std::string& size) : at_(at) {
    fs::create_directories(at_);
    mounted_ = std::system(("mount -t tmpfs -o size=" + size + " tmpfs " + at_.string() + " 2>/dev/null").c_str()) == 0;
  }
  ~SmallTmpfs() {
    if (mounted_) (void)std::system(("umount " + at_.string()).c_str());
  }
  bool mounted() const { return mounted_; }

 private:
  fs::path at_;
  bool mounted_ = false;
};

// The disk fills while parts are written: the command fails naming the file
// and the cause; the job stays SUCCEEDED on the server, which keeps serving,
// and a fetch into a directory with room writes everything. The same for
// `volseg segment`.
TEST(ServiceE2E, DiskFullDuringExportFailsClearlyAndTheServerKeepsServing) {
  const fs::path dir = test::temp_dir();
  SmallTmpfs full(dir / "full", "96k");
  if (!full.mounted()) GTEST_SKIP() << "cannot mount a tmpfs here (needs root and CAP_SYS_ADMIN)";
  Server server({"--workers", "1"}, dir);
  const std::string at = " --server " + server.address();
  CliRun s = volseg_cli("submit " + sample_drc(dir, 4).string() + at + " --target-tets 3000 -q --format stl -o " +
                        (dir / "full" / "out").string());
  EXPECT_NE(s.code, 0) << s.out;
  EXPECT_NE(s.err.find("No space left on device"), std::string::npos) << s.err;
  EXPECT_NE(s.err.find((dir / "full" / "out").string()), std::string::npos) << s.err;
  CliRun l = volseg_cli("jobs list" + at + " --state SUCCEEDED --json");
  ASSERT_EQ(l.code, 0) << l.err;
  json list = json::parse(l.out);
  ASSERT_EQ(list.size(), 1u) << l.out;
  const std::string id = list[0]["id"];
  CliRun f = volseg_cli("jobs fetch " + id + at + " -o " + (dir / "room").string() + " --format stl -q");
  EXPECT_EQ(f.code, 0) << f.err;
  EXPECT_TRUE(fs::exists(dir / "room" / "report.json"));
  CliRun local = volseg_cli("segment " + sample_drc(dir, 4).string() + " --target-tets 3000 -q --format stl -o " +
                            (dir / "full" / "local").string());
  EXPECT_NE(local.code, 0);
  EXPECT_NE(local.err.find("No space left on device"), std::string::npos) << local.err;
  EXPECT_EQ(job_json(id, at).value("state", ""), "SUCCEEDED");
}

}  // namespace
}  // namespace volseg
