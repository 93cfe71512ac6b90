// The only file that includes tetgen.h. See tetgen_runner.h.
#include "detail/tetgen_runner.h"
#include "detail/huge_pages.h"

#include <tetgen.h>

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <memory>
#include <new>
#include <optional>
#include <sstream>
#include <string>
#include <thread>

namespace volseg::detail {
namespace {

using Clock = std::chrono::steady_clock;

// Codes of our own, beside TetGen's terminatetetgen() codes (1..10).
constexpr int64_t kUnknownException = 1000;
constexpr int64_t kNotLinear = 1001;  // tets with other than 4 corners

// The child's reply: this header, then points (doubles), tets, neighbours,
// faces and markers (int32), each present as the counts say. The payload
// goes into a memfd the parent made before the fork, written before the
// header, so the header on the pipe says it is all there; the parent maps
// the memfd and copies the arrays out (one copy, where a pipe read moves
// 64 KB per wake-up through the kernel: ~0.1 CPU s for the 45 MB of a
// 1.2M-tet mesh). Without a memfd (memfd_create failed) the payload follows
// the header on the pipe.
struct WireHeader {
  uint64_t magic = 0;
  int64_t error = 0;  // 0, a TetGen code, or kUnknownException
  int64_t num_points = 0;
  int64_t num_tets = 0;
  int64_t has_neighbors = 0;
  int64_t num_faces = 0;
  int64_t has_markers = 0;
  int64_t in_memfd = 0;  // the payload is in the memfd, not on the pipe
  double seconds = 0;
};
constexpr uint64_t kMagic = 0x766f6c7365677432ull;  // "volsegt2"

uint64_t payload_bytes(const WireHeader& h) {
  uint64_t p = static_cast<uint64_t>(h.num_points), t = static_cast<uint64_t>(h.num_tets),
           f = static_cast<uint64_t>(h.num_faces);
  return p * 3 * sizeof(double) + t * 4 * sizeof(int32_t) * (h.has_neighbors ? 2 : 1) +
         f * 3 * sizeof(int32_t) + (h.has_markers ? f * sizeof(int32_t) : 0);
}

// -r's input: a mesh TetGen made, with its boundary faces and their markers
// (which the refined mesh's boundary faces inherit).
std::unique_ptr<tetgenio> make_mesh_input(const TetgenOutput& m) {
  auto in = std::make_unique<tetgenio>();
  in->firstnumber = 0;
  in->numberofpoints = static_cast<int>(m.points.size() / 3);
  in->pointlist = new REAL[m.points.size()];
  std::copy(m.points.begin(), m.points.end(), in->pointlist);
  in->numberofcorners = 4;
  in->numberoftetrahedra = static_cast<int>(m.tets.size() / 4);
  in->tetrahedronlist = new int[m.tets.size()];
  std::copy(m.tets.begin(), m.tets.end(), in->tetrahedronlist);
  in->numberoftrifaces = static_cast<int>(m.faces.size() / 3);
  in->trifacelist = new int[m.faces.size()];
  std::copy(m.faces.begin(), m.faces.end(), in->trifacelist);
  if (m.face_markers.size() == m.faces.size() / 3) {
    in->trifacemarkerlist = new int[m.face_markers.size()];
    std::copy(m.face_markers.begin(), m.face_markers.end(), in->trifacemarkerlist);
  }
  return in;
}

// -i's input: the points TetGen inserts into its mesh (TetgenRequest::add_points).
std::unique_ptr<tetgenio> make_added_points(const std::vector<double>& points) {
  auto add = std::make_unique<tetgenio>();
  add->firstnumber = 0;
  add->numberofpoints = static_cast<int>(points.size() / 3);
  add->pointlist = new REAL[points.size()];
  std::copy(points.begin(), points.end(), add->pointlist);
  return add;
}

// What TetGen reads: the mesh or PLC, and the points to insert (or null).
struct TetgenInputs {
  std::unique_ptr<tetgenio> in;
  std::unique_ptr<tetgenio> add;
};

// Owns the input PLC; tetgenio's destructor frees what we allocate with new[].
std::unique_ptr<tetgenio> make_input(const TriMesh& surface, const TetgenRequest& req) {
  if (req.refine_from) return make_mesh_input(*req.refine_from);
  auto in = std::make_unique<tetgenio>();
  in->firstnumber = 0;
  in->numberofpoints = static_cast<int>(surface.positions.size());
  in->pointlist = new REAL[surface.positions.size() * 3];
  for (size_t v = 0; v < surface.positions.size(); ++v)
    for (int k = 0; k < 3; ++k) in->pointlist[3 * v + k] = surface.positions[v][k];
  const size_t nf = surface.triangles.size();
  in->numberoffacets = static_cast<int>(nf);
  in->facetlist = new tetgenio::facet[nf];
  in->facetmarkerlist = new int[nf];
  for (size_t f = 0; f < nf; ++f) {
    tetgenio::facet& facet = in->facetlist[f];
    tetgenio::init(&facet);
    facet.numberofpolygons = 1;
    facet.polygonlist = new tetgenio::polygon[1];
    tetgenio::init(&facet.polygonlist[0]);
    facet.polygonlist[0].numberofvertices = 3;
    facet.polygonlist[0].vertexlist = new int[3];
    for (int k = 0; k < 3; ++k)
      facet.polygonlist[0].vertexlist[k] = static_cast<int>(surface.triangles[f][k]);
    // One facet per input triangle, marker = face index + 1, so every output
    // boundary face names the input triangle it lies on.
    in->facetmarkerlist[f] = static_cast<int>(f + 1);
  }
  return in;
}

TetgenInputs make_inputs(const TriMesh& surface, const TetgenRequest& req) {
  TetgenInputs t;
  t.in = make_input(surface, req);
  if (req.add_points && !req.add_points->empty()) t.add = make_added_points(*req.add_points);
  return t;
}

double seconds_between(const timespec& a, const timespec& b) {
  return static_cast<double>(b.tv_sec - a.tv_sec) + 1e-9 * static_cast<double>(b.tv_nsec - a.tv_nsec);
}

// Calls TetGen, catching what it throws; the error code lands in *error.
void call_tetgen(char* switches, const TetgenInputs& in, tetgenio* out, int64_t* error,
                 double* seconds) {
  timespec t0{}, t1{};
  clock_gettime(CLOCK_MONOTONIC, &t0);  // async-signal-safe, fine in the child
  try {
    tetrahedralize(switches, in.in.get(), out, in.add.get());
    *error = 0;
  } catch (int code) {
    *error = code == 0 ? 2 : code;
  } catch (const std::bad_alloc&) {
    *error = 1;
  } catch (...) {
    *error = kUnknownException;
  }
  clock_gettime(CLOCK_MONOTONIC, &t1);
  *seconds = seconds_between(t0, t1);
}

WireHeader header_of(const tetgenio& out, int64_t error, double seconds) {
  WireHeader h;
  h.magic = kMagic;
  h.error = error;
  h.seconds = seconds;
  if (error == 0 && out.numberofcorners != 4) h.error = kNotLinear;
  if (h.error == 0) {
    h.num_points = out.pointlist ? out.numberofpoints : 0;
    h.num_tets = out.tetrahedronlist ? out.numberoftetrahedra : 0;
    h.has_neighbors = out.neighborlist != nullptr && h.num_tets > 0;
    h.num_faces = out.trifacelist ? out.numberoftrifaces : 0;
    h.has_markers = out.trifacemarkerlist != nullptr && h.num_faces > 0;
  }
  return h;
}

bool write_all(int fd, const void* data, size_t n) {
  if (n == 0) return true;
  const char* p = static_cast<const char*>(data);
  while (n > 0) {
    ssize_t w = ::write(fd, p, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    p += w;
    n -= static_cast<size_t>(w);
  }
  return true;
}

// The forked child. The parent may be multi-threaded, so from here on only
// TetGen and write(2)/ftruncate/dup2/_exit run: no locks the parent's other threads
// might have held, no stdio flush, no destructors.
// parent: the pid that forked it. The child must not outlive its parent: a
// server killed with SIGKILL (or crashing) mid-job would otherwise leave its
// TetGen running or blocked on the pipe for ever, holding the job's memory.
// read_end: the pipe's other end, which the child closes: holding it, a
// child whose parent died would block for ever writing into its own pipe.
// memfd: where the payload goes (-1: after the header on the pipe).
bool write_payload(int fd, const WireHeader& h, const tetgenio& out) {
  return write_all(fd, out.pointlist, sizeof(double) * 3 * static_cast<size_t>(h.num_points)) &&
         write_all(fd, out.tetrahedronlist, sizeof(int32_t) * 4 * static_cast<size_t>(h.num_tets)) &&
         (!h.has_neighbors ||
          write_all(fd, out.neighborlist, sizeof(int32_t) * 4 * static_cast<size_t>(h.num_tets))) &&
         write_all(fd, out.trifacelist, sizeof(int32_t) * 3 * static_cast<size_t>(h.num_faces)) &&
         (!h.has_markers ||
          write_all(fd, out.trifacemarkerlist, sizeof(int32_t) * static_cast<size_t>(h.num_faces)));
}

[[noreturn]] void child_main(int fd, int read_end, int memfd, int devnull, char* switches,
                             const TetgenInputs& in, pid_t parent) {
  ::prctl(PR_SET_PDEATHSIG, SIGKILL);
  if (::getppid() != parent) _exit(4);  // the parent died before prctl took effect
  ::close(read_end);
  if (devnull >= 0) ::dup2(devnull, STDOUT_FILENO);  // TetGen printf()s even with -Q at times
  tetgenio out;
  int64_t error = 0;
  double seconds = 0;
  call_tetgen(switches, in, &out, &error, &seconds);
  WireHeader h = header_of(out, error, seconds);
  bool ok = true;
  if (h.error == 0 && memfd >= 0) {
    h.in_memfd = 1;
    ok = ::ftruncate(memfd, static_cast<off_t>(payload_bytes(h))) == 0 && write_payload(memfd, h, out);
  }
  ok = ok && write_all(fd, &h, sizeof h);
  if (ok && h.error == 0 && !h.in_memfd) ok = write_payload(fd, h, out);
  _exit(!ok ? 3 : (h.error == 0 ? 0 : 1));
}

Error tetgen_error(int64_t code) {
  return make_error(ErrorCode::kTetrahedralizationFailed,
                    "TetGen failed with code " + std::to_string(code) + ": " +
                        tetgen_error_meaning(static_cast<int>(code)));
}

// The payload's arrays in the order the child writes them, sized from the
// header: the reply is read straight into them (no staging buffer and copy).
struct Segment {
  char* data;
  size_t bytes;
};
std::vector<Segment> size_output(const WireHeader& h, TetgenOutput& out) {
  std::vector<Segment> seg;
  auto add = [&seg](auto& vec, size_t n) {
    reserve_huge(vec, n);  // tens of MB at 1M tets, written once by read(2)
    vec.resize(n);
    if (n) seg.push_back({reinterpret_cast<char*>(vec.data()), n * sizeof(vec[0])});
  };
  out.seconds = h.seconds;
  add(out.points, 3 * static_cast<size_t>(h.num_points));
  add(out.tets, 4 * static_cast<size_t>(h.num_tets));
  if (h.has_neighbors) add(out.neighbors, 4 * static_cast<size_t>(h.num_tets));
  add(out.faces, 3 * static_cast<size_t>(h.num_faces));
  if (h.has_markers) add(out.face_markers, static_cast<size_t>(h.num_faces));
  return seg;
}

void kill_and_reap(pid_t pid) {
  ::kill(pid, SIGKILL);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
}

constexpr const char* kTimeoutText = "TetGen did not finish within the timeout of ";
constexpr const char* kAbortText = " (SIGABRT: a failed internal assertion)";
constexpr const char* kCrashText = " (SIGSEGV: a crash inside TetGen)";

std::string describe_status(int status) {
  if (WIFSIGNALED(status)) {
    int sig = WTERMSIG(status);
    std::string s = "TetGen's process was killed by signal " + std::to_string(sig);
    if (sig == SIGABRT) s += kAbortText;
    else if (sig == SIGSEGV) s += kCrashText;
    else if (sig == SIGKILL) s += " (SIGKILL: killed from outside, e.g. out of memory)";
    return s;
  }
  if (WIFEXITED(status)) return "TetGen's process exited with status " + std::to_string(WEXITSTATUS(status));
  return "TetGen's process ended with wait status " + std::to_string(status);
}

// One TetGen child process: forked by start(), advanced by step() until it
// returns the outcome; the destructor kills and reaps a child still running.
class Child {
 public:
  Child() = default;
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;
  ~Child() {
    if (pid_ > 0) kill_and_reap(pid_);
    if (fd_ >= 0) ::close(fd_);
    if (memfd_ >= 0) ::close(memfd_);
  }

  Status start(const TriMesh& surface, const TetgenRequest& req) {
    req_ = req;
    TetgenInputs in;
    try {
      in = make_inputs(surface, req);
    } catch (const std::bad_alloc&) {
      return make_error(ErrorCode::kTetrahedralizationFailed, "out of memory building TetGen's input");
    }
    std::vector<char> switches(req.switches.begin(), req.switches.end());
    switches.push_back('\0');
    int fds[2];
    if (::pipe2(fds, O_CLOEXEC) != 0)
      return make_error(ErrorCode::kTetrahedralizationFailed,
                        std::string("pipe2 failed: ") + std::strerror(errno));
    int devnull = ::open("/dev/null", O_WRONLY | O_CLOEXEC);
    memfd_ = ::memfd_create("volseg-tetgen", MFD_CLOEXEC);  // -1: the payload comes on the pipe
    start_ = Clock::now();
    const pid_t parent = ::getpid();
    pid_t pid = ::fork();
    if (pid < 0) {
      int e = errno;
      ::close(fds[0]);
      ::close(fds[1]);
      if (devnull >= 0) ::close(devnull);
      return make_error(ErrorCode::kTetrahedralizationFailed,
                        std::string("fork failed: ") + std::strerror(e));
    }
    if (pid == 0) child_main(fds[1], fds[0], memfd_, devnull, switches.data(), in, parent);
    pid_ = pid;
    ::close(fds[1]);
    if (devnull >= 0) ::close(devnull);
    fd_ = fds[0];
    ::fcntl(fd_, F_SETFL, ::fcntl(fd_, F_GETFL) | O_NONBLOCK);
    return {};
  }

  int fd() const { return fd_; }
  double elapsed() const { return std::chrono::duration<double>(Clock::now() - start_).count(); }
  // The running child's user + system CPU seconds (/proc/PID/stat fields 14
  // and 15); negative when it cannot be read.
  double cpu_seconds() const {
    std::ifstream in("/proc/" + std::to_string(pid_) + "/stat");
    std::string stat((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const size_t close = stat.rfind(')');  // the command name may hold spaces
    if (pid_ <= 0 || close == std::string::npos) return -1;
    std::istringstream fields(stat.substr(close + 1));
    std::string skip;
    for (int i = 3; i < 14; ++i) fields >> skip;  // state .. cmajflt
    long long utime = -1, stime = -1;
    fields >> utime >> stime;
    if (!fields || utime < 0 || stime < 0) return -1;
    return static_cast<double>(utime + stime) / static_cast<double>(::sysconf(_SC_CLK_TCK));
  }
  const TetgenRequest& request() const { return req_; }

  // Reads what the child sent; the outcome once it is known (the output, or
  // why there is none: a timeout, a crash, TetGen's error), nullopt while it runs.
  std::optional<Result<TetgenOutput>> step() {
    if (Status s = drain(); !s.ok()) return stop(s.error());
    if (!(complete_ || eof_ || reaped_)) {
      pid_t w = ::waitpid(pid_, &status_, WNOHANG);
      if (w == pid_ || (w < 0 && errno == ECHILD)) {
        if (w != pid_) status_ = -1;  // ECHILD: SIGCHLD ignored, the child reaped itself
        reaped_ = true;
        pid_ = 0;
        if (Status s = drain(); !s.ok()) return stop(s.error());  // it may have written before exiting
      }
    }
    if (complete_ || eof_ || reaped_) return finish();
    if (auto late = past_timeout()) return stop(make_error(ErrorCode::kTetrahedralizationFailed, *late));
    return std::nullopt;
  }

  // Why the child is past its timeout, nullopt while it is not.
  std::optional<std::string> past_timeout() const {
    if (req_.timeout_s <= 0) return std::nullopt;
    const double wall = elapsed();
    if (wall <= req_.timeout_s) return std::nullopt;  // TetGen is one thread: CPU time <= wall time
    const std::string limit = kTimeoutText + std::to_string(req_.timeout_s) + " s";
    if (!req_.timeout_on_cpu) return limit;
    if (wall > 4 * req_.timeout_s) return limit + " (4 x that in wall time, without using the CPU)";
    const double cpu = cpu_seconds();
    if (cpu < 0) return limit + " (its CPU time unreadable: wall time)";
    if (cpu > req_.timeout_s) return limit + " of CPU time";
    return std::nullopt;
  }

  // Kills the child (a cancel, or the race's other runner won).
  Error stop(Error why) {
    if (pid_ > 0) kill_and_reap(pid_);
    pid_ = 0;
    return why;
  }

 private:
  // A leaked copy of the write end (another thread's fork) can delay EOF, so
  // completion is decided by the byte count and by the child's exit.
  Status drain() {
    while (true) {
      char* dst;
      size_t room;
      if (!have_header_) {
        dst = reinterpret_cast<char*>(&header_) + got_;
        room = sizeof header_ - got_;
      } else {
        while (seg_ < segments_.size() && seg_got_ == segments_[seg_].bytes) ++seg_, seg_got_ = 0;
        if (seg_ == segments_.size()) return {};
        dst = segments_[seg_].data + seg_got_;
        room = segments_[seg_].bytes - seg_got_;
      }
      if (room == 0) return {};
      ssize_t n = ::read(fd_, dst, room);
      if (n > 0) {
        got_ += static_cast<size_t>(n);
        if (have_header_) seg_got_ += static_cast<size_t>(n);
        if (!have_header_ && got_ == sizeof header_) {
          if (Status s = accept_header(); !s.ok()) return s;
        }
        if (have_header_ && got_ == need_) complete_ = true;
        continue;
      }
      if (n == 0) {
        eof_ = true;
        return {};
      }
      if (errno == EINTR) continue;
      if (errno == EAGAIN || errno == EWOULDBLOCK) return {};
      return make_error(ErrorCode::kInternal, std::string("reading from TetGen's process: ") +
                                                  std::strerror(errno));
    }
  }

  Status accept_header() {
    const WireHeader& h = header_;
    if (h.magic != kMagic || h.num_points < 0 || h.num_tets < 0 || h.num_faces < 0 ||
        h.num_points > std::numeric_limits<int32_t>::max() ||
        h.num_tets > std::numeric_limits<int32_t>::max() ||
        h.num_faces > std::numeric_limits<int32_t>::max())
      return make_error(ErrorCode::kInternal, "garbled reply from TetGen's process");
    have_header_ = true;
    need_ = payload_bytes(h);
    try {
      segments_ = size_output(h, out_);
    } catch (const std::bad_alloc&) {
      return make_error(ErrorCode::kTetrahedralizationFailed, "out of memory receiving TetGen's output");
    }
    got_ = 0;
    if (h.in_memfd) return copy_from_memfd();
    return {};
  }

  // The payload the child put into the memfd before its header: mapped and
  // copied into out_'s arrays, then the memfd closed (freeing its pages).
  Status copy_from_memfd() {
    struct stat st{};
    if (memfd_ < 0 || ::fstat(memfd_, &st) != 0 || static_cast<uint64_t>(st.st_size) != need_)
      return make_error(ErrorCode::kInternal, "garbled reply from TetGen's process (its output's size)");
    if (need_ > 0) {
      void* map = ::mmap(nullptr, need_, PROT_READ, MAP_SHARED | MAP_POPULATE, memfd_, 0);
      if (map == MAP_FAILED)
        return make_error(ErrorCode::kTetrahedralizationFailed,
                          std::string("mapping TetGen's output: ") + std::strerror(errno));
      const char* src = static_cast<const char*>(map);
      for (const Segment& seg : segments_) std::memcpy(seg.data, src, seg.bytes), src += seg.bytes;
      ::munmap(map, need_);
    }
    (void)::ftruncate(memfd_, 0);  // frees the pages now, even if another child inherited the memfd
    ::close(memfd_);
    memfd_ = -1;
    got_ = need_;
    seg_ = segments_.size();
    complete_ = true;
    return {};
  }

  Result<TetgenOutput> finish() {
    if (pid_ > 0) {
      // The child exits right after its last write; give it a moment, then insist.
      const auto limit = Clock::now() + std::chrono::seconds(2);
      while (true) {
        pid_t w = ::waitpid(pid_, &status_, WNOHANG);
        if (w == pid_) break;
        if (w < 0 && errno != EINTR) {
          status_ = -1;  // ECHILD
          break;
        }
        if (Clock::now() > limit) {
          kill_and_reap(pid_);
          status_ = -1;
          break;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
      }
      pid_ = 0;
    }
    const int status = status_;
    const bool exited_ok = status == -1 || (WIFEXITED(status) && WEXITSTATUS(status) == 0);
    if (status != -1 && WIFSIGNALED(status))
      return make_error(ErrorCode::kTetrahedralizationFailed, describe_status(status));
    if (have_header_ && header_.error != 0) return tetgen_error(header_.error);
    if (!exited_ok || !complete_) {
      std::string what =
          status == -1 ? std::string("TetGen's process ended") : describe_status(status);
      return make_error(ErrorCode::kTetrahedralizationFailed,
                        what + " before sending its output (" +
                            (have_header_ ? std::to_string(got_) + " of " + std::to_string(need_) +
                                                " bytes"
                                          : std::string("no header")) +
                            ")");
    }
    return std::move(out_);
  }

  TetgenRequest req_;
  pid_t pid_ = 0;
  int fd_ = -1;
  int memfd_ = -1;  // the payload's memfd, shared with the child (-1: none, or copied)
  Clock::time_point start_;
  WireHeader header_;
  bool have_header_ = false;
  TetgenOutput out_;                // the payload's arrays, filled by drain()
  std::vector<Segment> segments_;   // out_'s arrays in the wire's order
  size_t seg_ = 0, seg_got_ = 0;    // the segment being read, and its bytes read
  size_t got_ = 0;     // bytes of the header, then of the payload
  uint64_t need_ = 0;  // payload bytes once the header is known
  bool eof_ = false, reaped_ = false, complete_ = false;
  int status_ = 0;
};

// Elapsed-time pseudo-progress: TetGen reports nothing while it runs.
void report_progress(const Child& c, Context& ctx) {
  ctx.progress("tetrahedralize",
               0.95 * (1 - std::exp(-c.elapsed() / std::max(c.request().expected_seconds, 0.1))));
}

void wait_for(const int* fds, int n) {
  pollfd p[2];
  for (int i = 0; i < n; ++i) p[i] = {fds[i], POLLIN, 0};
  ::poll(p, static_cast<nfds_t>(n), 50);
}

Result<TetgenOutput> run_isolated(const TriMesh& surface, const TetgenRequest& req, Context& ctx) {
  Child child;
  if (Status s = child.start(surface, req); !s.ok()) return s.error();
  ctx.progress("tetrahedralize", 0);
  while (true) {
    if (auto outcome = child.step()) {
      if (outcome->ok()) ctx.progress("tetrahedralize", 1);
      return std::move(*outcome);
    }
    if (Status c = ctx.check(); !c.ok()) return child.stop(c.error());
    report_progress(child, ctx);
    const int fd = child.fd();
    wait_for(&fd, 1);
  }
}

Result<TetgenOutput> run_in_process(const TriMesh& surface, const TetgenRequest& req,
                                    Context& ctx) {
  if (Status c = ctx.check(); !c.ok()) return c.error();
  ctx.progress("tetrahedralize", 0);
  std::vector<char> switches(req.switches.begin(), req.switches.end());
  switches.push_back('\0');
  try {
    const TetgenInputs in = make_inputs(surface, req);
    tetgenio out;
    int64_t error = 0;
    double seconds = 0;
    call_tetgen(switches.data(), in, &out, &error, &seconds);
    if (error != 0) return tetgen_error(error);
    WireHeader h = header_of(out, 0, seconds);
    if (h.error != 0) return tetgen_error(h.error);
    TetgenOutput result;
    result.seconds = seconds;
    result.points.assign(out.pointlist, out.pointlist + 3 * h.num_points);
    result.tets.assign(out.tetrahedronlist, out.tetrahedronlist + 4 * h.num_tets);
    if (h.has_neighbors) result.neighbors.assign(out.neighborlist, out.neighborlist + 4 * h.num_tets);
    result.faces.assign(out.trifacelist, out.trifacelist + 3 * h.num_faces);
    if (h.has_markers)
      result.face_markers.assign(out.trifacemarkerlist, out.trifacemarkerlist + h.num_faces);
    ctx.progress("tetrahedralize", 1);
    return result;
  } catch (const std::bad_alloc&) {
    return make_error(ErrorCode::kTetrahedralizationFailed, "out of memory around TetGen");
  }
}

}  // namespace

bool retry_may_help(const Error& error) {
  if (error.code != ErrorCode::kTetrahedralizationFailed) return false;
  const std::string& m = error.message;
  return m.rfind(kTimeoutText, 0) == 0 || m.find(kAbortText) != std::string::npos ||
         m.find(kCrashText) != std::string::npos;
}

const char* tetgen_error_meaning(int code) {
  switch (code) {
    case 1: return "out of memory";
    case 2: return "internal error in TetGen";
    case 3: return "the input surface intersects itself";
    case 4: return "a very small input feature (below TetGen's tolerance)";
    case 5: return "two very close input facets";
    case 10: return "an input error (e.g. duplicated points or invalid facets)";
    case kUnknownException: return "TetGen threw an unexpected exception";
    case kNotLinear: return "TetGen returned tets with other than 4 corners";
    default: return "unknown TetGen error";
  }
}

Result<TetgenOutput> run_tetgen_raw(const TriMesh& surface, const TetgenRequest& request,
                                    Context& ctx) {
  return request.isolate ? run_isolated(surface, request, ctx)
                         : run_in_process(surface, request, ctx);
}

RaceOutcome run_tetgen_race(const TriMesh& surface, const TetgenRequest& first,
                            const TetgenRequest& second,
                            const std::function<bool(const TetgenOutput&)>& good, Context& ctx) {
  RaceOutcome race;
  Child children[2];
  const TetgenRequest* reqs[2] = {&first, &second};
  bool running[2] = {false, false};
  std::optional<Result<TetgenOutput>> outcome[2];
  for (int i = 0; i < 2; ++i) {
    if (Status s = children[i].start(surface, *reqs[i]); !s.ok()) {
      outcome[i].emplace(s.error());
      continue;
    }
    running[i] = true;
  }
  ctx.progress("tetrahedralize", 0);
  // The first good output wins; an output that is not good waits for the
  // other runner and is kept only if that one fails too.
  int fallback = -1;
  while (running[0] || running[1]) {
    for (int i = 0; i < 2; ++i) {
      if (!running[i]) continue;
      auto o = children[i].step();
      if (!o) continue;
      running[i] = false;
      race.seconds[i] = children[i].elapsed();
      outcome[i] = std::move(*o);
      if (!outcome[i]->ok()) continue;
      if (good(outcome[i]->value())) {
        race.winner = i;
        const int other = 1 - i;
        if (running[other]) {
          race.seconds[other] = children[other].elapsed();
          outcome[other].emplace(children[other].stop(make_error(
              ErrorCode::kTetrahedralizationFailed, "stopped: the other switches finished first")));
          running[other] = false;
        }
        break;
      }
      if (fallback < 0) fallback = i;
    }
    if (race.winner >= 0) break;
    if (Status c = ctx.check(); !c.ok()) {
      for (int i = 0; i < 2; ++i)
        if (running[i]) (void)children[i].stop(c.error());
      race.output = c.error();
      return race;
    }
    int fds[2], n = 0;
    for (int i = 0; i < 2; ++i)
      if (running[i]) {
        report_progress(children[i], ctx);
        fds[n++] = children[i].fd();
      }
    if (n > 0) wait_for(fds, n);
  }
  if (race.winner < 0) race.winner = fallback;
  for (int i = 0; i < 2; ++i)
    if (i != race.winner && outcome[i] && !outcome[i]->ok()) race.loser_error[i] = outcome[i]->error().message;
  if (race.winner < 0) {  // both failed
    race.output = std::move(*outcome[0]);
    return race;
  }
  race.output = std::move(*outcome[race.winner]);
  ctx.progress("tetrahedralize", 1);
  return race;
}

}  // namespace volseg::detail
