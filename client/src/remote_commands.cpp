#include "cli_checks.h"
#include "cli_errors.h"
#include "remote_commands.h"

#include <CLI/CLI.hpp>
#include <google/protobuf/util/json_util.h>
#include <google/protobuf/util/time_util.h>
#include <nlohmann/json.hpp>
#include <pthread.h>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <ctime>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <thread>

#include "part_checksum.h"
#include "progress.h"
#include "service_client.h"
#include "volseg/discretize.h"
#include "volseg/io.h"

namespace volseg::cli {
namespace {

using client::ConnectOptions;
using client::ServiceClient;
using nlohmann::json;

// ---- arguments ---------------------------------------------------------------

struct Connection {
  std::string server = "127.0.0.1:50051";
  std::string token_file, tls_ca, tls_server_name;
  bool tls = false;
};

struct SubmitArgs {
  std::string input, outdir, format = "stl", proposal = "harmonic", interface = "staircase", smoothing = "de",
              extraction = "on", thin_walls = "on", flips = "on", trim = "on", label, key;
  uint64_t target_tets = 0, seed = 0;
  double max_edge = 0, radius_edge_ratio = 0, min_thickness = 0, clearance = 0, min_edge = 0;
  uint32_t rbf_max_points = 0, max_labels = 0, max_splits = 0;
  int upload_bits = -1;
  std::string upload_format = "auto";
  bool ascii = false, quiet = false, detach = false, allow_single_label = false, repair = false;
  CLI::Option *target_tets_opt = nullptr, *max_edge_opt = nullptr, *radius_edge_opt = nullptr, *proposal_opt = nullptr,
              *rbf_opt = nullptr, *seed_opt = nullptr, *max_labels_opt = nullptr,
              *smoothing_opt = nullptr, *min_thickness_opt = nullptr, *extraction_opt = nullptr,
              *max_splits_opt = nullptr, *clearance_opt = nullptr, *thin_walls_opt = nullptr,
              *min_edge_opt = nullptr, *flips_opt = nullptr, *trim_opt = nullptr, *interface_opt = nullptr;
};

struct JobsArgs {
  std::vector<std::string> states;
  std::string id, outdir, format;
  uint32_t page_size = 50;
  bool json = false, all = false, ascii = false, quiet = false;
};

int fail_status(const grpc::Status& s) {
  return fail_msg(client::describe(s), s.error_code() == grpc::StatusCode::INVALID_ARGUMENT ? 2 : 1);
}

void add_connection_options(CLI::App* cmd, Connection& c) {
  cmd->add_option("--server", c.server, "volseg-server address HOST:PORT (env VOLSEG_SERVER)")
      ->envname("VOLSEG_SERVER")
      ->capture_default_str();
  cmd->add_option("--auth-token-file", c.token_file,
                  "File with the bearer token (the server's --auth-token-file)")
      ->check(CLI::ExistingFile);
  cmd->add_flag("--tls", c.tls, "Connect with TLS, trusting the system roots");
  cmd->add_option("--tls-ca", c.tls_ca, "PEM roots to trust, e.g. the server's --tls-cert (implies --tls)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--tls-server-name", c.tls_server_name,
                  "Name to check in the server's certificate instead of HOST");
}

// The server's options, or an exit code.
std::optional<int> connect_options(const Connection& c, ConnectOptions& out) {
  out.server = c.server;
  out.tls = c.tls || !c.tls_ca.empty();
  out.tls_server_name = c.tls_server_name;
  if (!c.tls_ca.empty()) {
    auto pem = read_file_bytes(c.tls_ca);
    if (!pem) return fail_error(pem.error());
    out.tls_ca_pem = std::move(*pem);
  }
  if (!c.token_file.empty()) {
    auto bytes = read_file_bytes(c.token_file);
    if (!bytes) return fail_error(bytes.error());
    const std::string& t = *bytes;
    const auto first = t.find_first_not_of(" \t\r\n");
    const auto last = t.find_last_not_of(" \t\r\n");
    out.token = first == std::string::npos ? "" : t.substr(first, last - first + 1);
    if (out.token.empty()) return fail_msg("the token file " + c.token_file + " is empty", 2);
  }
  return std::nullopt;
}

// SIGINT/SIGTERM during a remote command: interrupt the call in flight. The
// signals are blocked before the channel's threads exist, and one thread
// waits for them.
class InterruptGuard {
 public:
  InterruptGuard() {
    sigemptyset(&set_);
    sigaddset(&set_, SIGINT);
    sigaddset(&set_, SIGTERM);
    pthread_sigmask(SIG_BLOCK, &set_, &old_);
  }
  ~InterruptGuard() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    pthread_sigmask(SIG_SETMASK, &old_, nullptr);
  }
  void watch(ServiceClient& client) {
    thread_ = std::thread([this, &client] {
      const timespec tick{0, 100'000'000};
      while (!stop_) {
        if (sigtimedwait(&set_, nullptr, &tick) > 0) {
          interrupted_ = true;
          client.interrupt();
        }
      }
    });
  }
  bool interrupted() const { return interrupted_; }

 private:
  sigset_t set_{}, old_{};
  std::thread thread_;
  std::atomic<bool> stop_{false}, interrupted_{false};
};

MeshFormat format_of_name(const std::string& file_name) {
  return format_from_path(file_name);
}

std::string with_extension(const std::string& name, MeshFormat f) {
  const auto dot = name.rfind('.');
  return (dot == std::string::npos ? name : name.substr(0, dot)) + "." + format_name(f);
}

v1::PartFormat to_part_format(MeshFormat f) {
  switch (f) {
    case MeshFormat::kPly: return v1::PART_FORMAT_PLY;
    case MeshFormat::kObj: return v1::PART_FORMAT_OBJ;
    case MeshFormat::k3mf: return v1::PART_FORMAT_3MF;
    case MeshFormat::kDraco: return v1::PART_FORMAT_DRACO;
    case MeshFormat::kOff: return v1::PART_FORMAT_OFF;
    default: return v1::PART_FORMAT_STL;
  }
}

std::string timestamp(const google::protobuf::Timestamp& t) {
  if (t.seconds() == 0 && t.nanos() == 0) return "-";
  const std::time_t s = static_cast<std::time_t>(t.seconds());
  std::tm tm{};
  localtime_r(&s, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%d %H:%M:%S", &tm);
  return buf;
}

std::string to_json(const google::protobuf::Message& m) {
  google::protobuf::util::JsonPrintOptions o;
  o.add_whitespace = true;
  o.preserve_proto_field_names = true;
  std::string s;
  (void)google::protobuf::util::MessageToJsonString(m, &s, o);
  return s;
}

// Exit code of a final job: 0, 2 for the caller's errors, 1 otherwise.
int exit_code_of(const v1::Job& job) {
  if (job.state() == v1::SUCCEEDED) return 0;
  return job.error().grpc_code() == static_cast<int>(grpc::StatusCode::INVALID_ARGUMENT) ? 2 : 1;
}

// Follows a job until its final state; on success `final_job` holds it with its result.
// Returns an exit code when it cannot follow it to the end.
std::optional<int> follow(ServiceClient& client, const std::string& id, ProgressPrinter& progress,
                          const InterruptGuard* guard, v1::Job* final_job) {
  int retries = 0;
  for (;;) {
    v1::JobEvent last;
    bool final = false;
    grpc::Status s = client.watch(id, [&](const v1::JobEvent& ev) {
      if (ev.state() == v1::QUEUED) {
        progress.update("queued", 0);
      } else if (ev.state() == v1::RUNNING && !ev.stage().empty()) {
        progress.update(ev.stage(), ev.progress());
      }
      if (ev.state() == v1::SUCCEEDED || ev.state() == v1::FAILED || ev.state() == v1::CANCELLED) {
        last = ev;
        final = true;
      }
      return true;
    });
    if (final) {
      progress.finish();
      final_job->set_id(id);
      final_job->set_state(last.state());
      *final_job->mutable_error() = last.error();
      *final_job->mutable_result() = last.result();
      return std::nullopt;
    }
    if (guard && guard->interrupted()) return std::optional<int>(1);
    const bool transient = s.error_code() == grpc::StatusCode::UNAVAILABLE ||
                           s.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED;
    if (!transient || ++retries > 5) {
      progress.finish();
      return fail_status(s);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(300 * retries));
  }
}

// Writes OUTDIR as `volseg segment` does: part files, assembly.3mf, report.json.
int write_outdir(ServiceClient& client, const std::string& id, const v1::JobResult& result,
                 const std::string& outdir, MeshFormat format, bool ascii, bool quiet,
                 std::vector<std::string>* written_names) {
  ProgressPrinter progress(quiet);
  std::vector<std::string> bytes;
  grpc::Status s = client.fetch_parts(id, result, &bytes, 3, [&](uint64_t done, uint64_t total) {
    progress.update("download", total ? static_cast<double>(done) / static_cast<double>(total) : 1.0);
  });
  progress.finish();
  if (!s.ok()) return fail_status(s);

  std::error_code ec;
  std::filesystem::create_directories(outdir, ec);
  if (ec) return fail_msg("cannot create output directory " + outdir + ": " + ec.message());
  WriteOptions wo;
  wo.binary = !ascii;
  std::vector<AttributedMesh> meshes;
  std::vector<std::string> names;
  bool renamed = false;
  for (int i = 0; i < result.parts_size(); ++i) {
    const v1::PartInfo& info = result.parts(i);
    auto mesh = read_mesh_from_memory(bytes[static_cast<size_t>(i)], MeshFormat::kDraco);
    if (!mesh) return fail_msg("part " + std::to_string(i) + " does not decode: " + mesh.error().to_string());
    std::string name = info.file_name();
    if (format_of_name(name) != format) {
      name = with_extension(name, format);
      renamed = true;
    }
    if (auto st = write_mesh(std::filesystem::path(outdir) / name, mesh.value(), format, wo); !st)
      return fail_error(st.error());
    meshes.push_back(std::move(mesh.value()));
    names.push_back(name);
  }
  std::vector<NamedPart> objects;
  for (size_t i = 0; i < meshes.size(); ++i)
    objects.push_back({std::filesystem::path(names[i]).stem().string(), &meshes[i]});
  if (auto st = write_3mf_objects(std::filesystem::path(outdir) / "assembly.3mf", objects); !st)
    return fail_error(st.error());
  std::string report = result.report_json();
  if (renamed) {
    // The job named its parts for another format: name the files written here.
    json j = json::parse(report, nullptr, false);
    if (j.is_object() && j["parts"].is_array())
      for (size_t i = 0; i < j["parts"].size() && i < names.size(); ++i) j["parts"][i]["file"] = names[i];
    report = j.dump(2) + "\n";
  }
  std::ofstream f(std::filesystem::path(outdir) / "report.json");
  f << report;
  f.close();  // the last bytes reach the disk here: a full disk shows only now
  if (!f) return fail_msg("cannot write " + outdir + "/report.json: " + std::strerror(errno));
  if (written_names) *written_names = names;
  return 0;
}

// The summary `volseg segment` prints, from the job's result.
void print_summary(const v1::JobResult& result, const std::vector<std::string>& names,
                   const std::string& outdir) {
  std::printf("%d parts from %llu tets in %.2f s -> %s\n", result.parts_size(),
              static_cast<unsigned long long>(result.tets()), result.pipeline_seconds(), outdir.c_str());
  json j = json::parse(result.report_json(), nullptr, false);
  for (int i = 0; i < result.parts_size(); ++i) {
    double volume = result.parts(i).volume_mm3(), outer = 0, interface = 0;
    if (j.is_object() && j["parts"].is_array() && static_cast<size_t>(i) < j["parts"].size()) {
      outer = j["parts"][static_cast<size_t>(i)].value("outer_area_mm2", 0.0);
      interface = j["parts"][static_cast<size_t>(i)].value("interface_area_mm2", 0.0);
    }
    std::printf("  %s  volume %.1f mm^3, outer %.1f mm^2, interface %.1f mm^2\n",
                names[static_cast<size_t>(i)].c_str(), volume, outer, interface);
  }
}

// After writing OUTDIR: warnings, the verification verdict, the summary.
int finish_outdir(const v1::JobResult& result, const std::vector<std::string>& names,
                  const std::string& outdir, bool quiet) {
  for (const auto& w : result.warnings()) std::fprintf(stderr, "volseg: warning: %s\n", w.c_str());
  if (!result.verified()) {
    std::fprintf(stderr, "volseg: error: parts written to %s but verification failed: %s\n",
                 outdir.c_str(), result.verify_message().c_str());
    return 1;
  }
  if (!quiet) print_summary(result, names, outdir);
  return 0;
}

// ---- submit --------------------------------------------------------------------

Error invalid(std::string message) {
  return make_error(ErrorCode::kInvalidOption, std::move(message));
}

// The job's options from the command line's.
Status set_options(const SubmitArgs& a, v1::SegmentOptions& o) {
  // Only what was given on the command line: the server's defaults apply to the rest.
  if (a.max_labels_opt->count()) o.mutable_validate()->set_max_labels(a.max_labels);
  if (a.allow_single_label) o.mutable_validate()->set_allow_single_label(true);
  if (a.repair) o.mutable_validate()->set_repair(true);
  if (a.target_tets_opt->count()) o.mutable_discretize()->set_target_tets(a.target_tets);
  if (a.max_edge_opt->count()) o.mutable_discretize()->set_max_edge_mm(a.max_edge);
  if (a.radius_edge_opt->count())
    o.mutable_discretize()->set_radius_edge_ratio(a.radius_edge_ratio);
  if (a.proposal_opt->count()) {
    if (a.proposal == "harmonic")
      o.mutable_partition()->set_proposal(v1::PROPOSAL_HARMONIC);
    else if (a.proposal == "rbf")
      o.mutable_partition()->set_proposal(v1::PROPOSAL_RBF);
    else
      return invalid("--proposal must be harmonic or rbf, got '" + a.proposal + "'");
  }
  if (a.interface_opt->count())
    o.mutable_partition()->set_interface(a.interface == "level-set" ? v1::INTERFACE_LEVEL_SET
                                                                    : v1::INTERFACE_STAIRCASE);
  if (a.rbf_opt->count()) o.mutable_partition()->set_rbf_max_points(a.rbf_max_points);
  if (a.smoothing_opt->count()) {
    if (a.smoothing == "de")
      o.mutable_smoothing()->set_method(v1::SMOOTHING_DE);
    else if (a.smoothing == "fairing")
      o.mutable_smoothing()->set_method(v1::SMOOTHING_FAIRING);
    else if (a.smoothing == "none")
      o.mutable_smoothing()->set_method(v1::SMOOTHING_NONE);
    else
      return invalid("--smoothing must be de, fairing or none, got '" + a.smoothing + "'");
  }
  if (a.min_thickness_opt->count()) o.mutable_smoothing()->set_min_thickness_mm(a.min_thickness);
  if (a.extraction_opt->count()) {
    if (a.extraction != "on" && a.extraction != "off")
      return invalid("--extraction must be on or off, got '" + a.extraction + "'");
    o.mutable_extraction()->set_enabled(a.extraction == "on");
  }
  if (a.max_splits_opt->count()) o.mutable_extraction()->set_max_splits(a.max_splits);
  if (a.thin_walls_opt->count()) o.mutable_partition()->set_thin_walls(a.thin_walls == "on");
  if (a.min_edge_opt->count()) o.mutable_extraction()->set_min_edge_mm(a.min_edge);
  if (a.flips_opt->count()) o.mutable_extraction()->set_flips(a.flips == "on");
  if (a.trim_opt->count()) o.mutable_extraction()->set_trim(a.trim == "on");
  if (a.seed_opt->count()) o.set_seed(a.seed);
  if (a.clearance_opt->count()) o.set_clearance_mm(a.clearance);
  return {};
}

// The upload: a Draco file as it is; anything else as lossless binary PLY
// (auto, ply) so that the server segments exactly what `segment` reads, or
// converted to Draco (drc: float32 unless --upload-bits).
Result<std::string> upload_bytes(const SubmitArgs& a, v1::JobHeader& header) {
  const bool is_draco = format_from_path(a.input) == MeshFormat::kDraco;
  if (is_draco && a.upload_format != "ply") return read_file_bytes(a.input);
  auto mesh = read_mesh(a.input);
  if (!mesh) return mesh.error();
  const bool ply = a.upload_format != "drc";
  WriteOptions wo;
  wo.draco_position_bits = a.upload_bits;
  auto bytes = write_mesh_to_memory(mesh.value(), ply ? MeshFormat::kPly : MeshFormat::kDraco, wo);
  if (!bytes) return bytes.error();
  if (ply) header.set_input_format(v1::INPUT_FORMAT_PLY);
  return std::move(bytes.value());
}

// Uploads, then (unless --detach) follows the job to its end and writes its parts.
int submit_and_follow(const SubmitArgs& a, const Connection& conn, const v1::JobHeader& header,
                      const std::string& upload, MeshFormat format) {
  ConnectOptions co;
  if (auto rc = connect_options(conn, co)) return *rc;
  InterruptGuard guard;
  ServiceClient client(co);
  guard.watch(client);
  ProgressPrinter progress(a.quiet);
  v1::Job job;
  grpc::Status s = client.submit(header, upload, &job, [&](uint64_t sent, uint64_t total) {
    progress.update("upload", total ? static_cast<double>(sent) / static_cast<double>(total) : 1.0);
  });
  if (!s.ok()) {
    progress.finish();
    return fail_status(s);
  }
  if (a.detach) {
    progress.finish();
    std::printf("%s\n", job.id().c_str());
    return 0;
  }
  v1::Job final_job;
  if (auto rc = follow(client, job.id(), progress, &guard, &final_job)) {
    if (guard.interrupted()) {
      // Ctrl-C on `volseg submit` stops the job, as it does for `volseg segment`.
      ServiceClient fresh(co);
      v1::Job cancelled;
      (void)fresh.cancel(job.id(), &cancelled);
      return fail_msg("CANCELLED: job " + job.id() + " was cancelled");
    }
    return *rc;
  }
  if (final_job.state() != v1::SUCCEEDED)
    return fail_msg(final_job.error().code() + ": " + final_job.error().message(),
                    exit_code_of(final_job));
  std::vector<std::string> names;
  if (int rc = write_outdir(client, job.id(), final_job.result(), a.outdir, format, a.ascii,
                            a.quiet, &names))
    return rc;
  return finish_outdir(final_job.result(), names, a.outdir, a.quiet);
}

int run_submit(const SubmitArgs& a, const Connection& conn) {
  v1::JobHeader header;
  if (Status st = set_options(a, *header.mutable_options()); !st.ok())
    return fail_error(st.error());
  const MeshFormat format = parse_format(a.format);
  if (format == MeshFormat::kUnknown)
    return fail_msg(
        "INVALID_OPTION: --format must be stl, ply, obj, 3mf or drc, got '" + a.format + "'", 2);
  header.mutable_options()->set_part_format(to_part_format(format));
  if (!a.detach && a.outdir.empty())
    return fail_msg("INVALID_OPTION: -o OUTDIR is required without --detach", 2);
  header.set_input_name(a.input);
  header.set_client_label(a.label);
  header.set_idempotency_key(a.key);
  auto upload = upload_bytes(a, header);
  if (!upload) return fail_error(upload.error());
  return submit_and_follow(a, conn, header, upload.value(), format);
}

// ---- jobs ----------------------------------------------------------------------

std::string progress_text(const v1::Job& j) {
  if (j.state() != v1::RUNNING) return "";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%s %3.0f%%", j.stage().c_str(), j.progress() * 100);
  return buf;
}

int run_list(const JobsArgs& a, ServiceClient& client) {
  v1::ListJobsRequest req;
  for (const auto& name : a.states) {
    v1::JobState st;
    if (!v1::JobState_Parse(name, &st) || st == v1::JOB_STATE_UNSPECIFIED)
      return fail_msg(
          "INVALID_OPTION: --state must be QUEUED, RUNNING, SUCCEEDED, FAILED or CANCELLED, got '" +
              name + "'",
          2);
    req.add_states(st);
  }
  req.set_page_size(a.page_size);
  json out = json::array();
  bool header = false;
  for (;;) {
    v1::ListJobsResponse resp;
    grpc::Status s = client.list(req, &resp);
    if (!s.ok()) return fail_status(s);
    for (const auto& j : resp.jobs()) {
      if (a.json) {
        out.push_back(json::parse(to_json(j)));
        continue;
      }
      if (!header) {
        std::printf("%-20s %-10s %-19s %-18s %9s  %s\n", "ID", "STATE", "CREATED", "PROGRESS",
                    "FACES", "LABEL");
        header = true;
      }
      std::printf("%-20s %-10s %-19s %-18s %9llu  %s\n", j.id().c_str(),
                  v1::JobState_Name(j.state()).c_str(), timestamp(j.create_time()).c_str(),
                  progress_text(j).c_str(), static_cast<unsigned long long>(j.input_faces()),
                  j.client_label().c_str());
    }
    if (!a.all || resp.next_page_token().empty()) break;
    req.set_page_token(resp.next_page_token());
  }
  if (a.json) std::printf("%s\n", out.dump(2).c_str());
  else if (!header) std::printf("no jobs\n");
  return 0;
}

void print_job(const v1::Job& j) {
  std::printf("job %s: %s\n", j.id().c_str(), v1::JobState_Name(j.state()).c_str());
  if (!j.input_name().empty()) std::printf("  input     %s (%llu faces, %llu bytes)\n", j.input_name().c_str(),
                                           static_cast<unsigned long long>(j.input_faces()),
                                           static_cast<unsigned long long>(j.input_bytes()));
  if (!j.client_label().empty()) std::printf("  label     %s\n", j.client_label().c_str());
  std::printf("  created   %s\n  started   %s\n  ended     %s\n", timestamp(j.create_time()).c_str(),
              timestamp(j.start_time()).c_str(), timestamp(j.end_time()).c_str());
  if (j.state() == v1::QUEUED) std::printf("  queue     position %u\n", j.queue_position());
  if (j.state() == v1::RUNNING)
    std::printf("  stage     %s %.0f%%%s\n", j.stage().c_str(), j.progress() * 100,
                j.cancel_requested() ? " (cancel requested)" : "");
  if (j.has_error()) std::printf("  error     %s: %s\n", j.error().code().c_str(), j.error().message().c_str());
  if (j.has_result()) {
    const auto& r = j.result();
    std::printf("  result    %d parts, %llu tets, %.2f s, verified %s\n", r.parts_size(),
                static_cast<unsigned long long>(r.tets()), r.pipeline_seconds(), r.verified() ? "yes" : "no");
    for (const auto& p : r.parts())
      std::printf("    %-32s %8llu faces  %12.1f mm^3  %8llu bytes  sha256 %s\n", p.file_name().c_str(),
                  static_cast<unsigned long long>(p.faces()), p.volume_mm3(),
                  static_cast<unsigned long long>(p.draco_bytes()),
                  p.sha256().size() == 32 ? proto::to_hex([&] {
                    proto::Sha256 d{};
                    std::copy(p.sha256().begin(), p.sha256().end(), d.begin());
                    return d;
                  }()).substr(0, 16).c_str() : "-");
  }
}

int run_get(const JobsArgs& a, ServiceClient& client) {
  v1::Job j;
  grpc::Status s = client.get(a.id, &j);
  if (!s.ok()) return fail_status(s);
  if (a.json) std::printf("%s\n", to_json(j).c_str());
  else print_job(j);
  return 0;
}

int run_cancel(const JobsArgs& a, ServiceClient& client) {
  v1::Job j;
  grpc::Status s = client.cancel(a.id, &j);
  if (!s.ok()) return fail_status(s);
  std::printf("job %s: %s%s\n", j.id().c_str(), v1::JobState_Name(j.state()).c_str(),
              j.state() == v1::RUNNING && j.cancel_requested() ? " (cancel requested; stops within about a second)" : "");
  return 0;
}

int run_fetch(const JobsArgs& a, ServiceClient& client) {
  v1::Job j;
  grpc::Status s = client.get(a.id, &j);
  if (!s.ok()) return fail_status(s);
  if (j.state() != v1::SUCCEEDED)
    return fail_msg("job " + a.id + " is " + v1::JobState_Name(j.state()) + "; only SUCCEEDED jobs have parts");
  MeshFormat format = MeshFormat::kUnknown;
  if (!a.format.empty()) {
    format = parse_format(a.format);
    if (format == MeshFormat::kUnknown)
      return fail_msg("INVALID_OPTION: --format must be stl, ply, obj, 3mf or drc, got '" + a.format + "'", 2);
  } else {
    format = j.result().parts_size() ? format_of_name(j.result().parts(0).file_name()) : MeshFormat::kStl;
  }
  std::vector<std::string> names;
  if (int rc = write_outdir(client, a.id, j.result(), a.outdir, format, a.ascii, a.quiet, &names)) return rc;
  return finish_outdir(j.result(), names, a.outdir, a.quiet);
}

int run_watch(const JobsArgs& a, const ConnectOptions& co) {
  InterruptGuard guard;
  ServiceClient client(co);
  guard.watch(client);
  ProgressPrinter progress(a.quiet);
  v1::Job final_job;
  if (auto rc = follow(client, a.id, progress, &guard, &final_job)) return *rc;
  std::printf("job %s: %s\n", a.id.c_str(), v1::JobState_Name(final_job.state()).c_str());
  if (final_job.state() != v1::SUCCEEDED)
    return fail_msg(final_job.error().code() + ": " + final_job.error().message(), exit_code_of(final_job));
  return 0;
}

// `submit`'s options, in the order `submit --help` lists them: the input
// and the part files; the size; the methods; extraction; the job itself.
void add_submit_files(CLI::App* sub, SubmitArgs& sa) {
  sub->add_option("INPUT", sa.input, "Mesh file (obj, ply, off, stl, 3mf, drc)")->required();
  sub->add_option("-o,--output", sa.outdir, "Output directory (created)");
  sub->add_option("--format", sa.format, "Part file format: stl, ply, obj, 3mf, drc")->capture_default_str();
  sub->add_flag("--ascii", sa.ascii, "ASCII STL/PLY instead of binary");
}

void add_submit_size(CLI::App* sub, SubmitArgs& sa) {
  sa.target_tets_opt = sub->add_option("--target-tets", sa.target_tets,
                                       "Approximate number of tetrahedra (resolution; server default if unset)");
  sa.max_edge_opt = sub->add_option("--max-edge", sa.max_edge, "Tet edge length in mm (overrides --target-tets)")
                        ->check(cli::finite_number())
                        ->excludes(sa.target_tets_opt);
  sa.radius_edge_opt = sub->add_option("--radius-edge-ratio", sa.radius_edge_ratio,
                                       "TetGen -q quality bound (1.1-100; larger, fewer tets over "
                                       "--target-tets; server default: 1.6)")
                           ->check(cli::finite_number())
      ->check(CLI::Range(kMinRadiusEdgeRatio, kMaxRadiusEdgeRatio));
}

void add_submit_methods(CLI::App* sub, SubmitArgs& sa) {
  sa.proposal_opt = sub->add_option("--proposal", sa.proposal,
                                    "Initial partition: harmonic (robust default) or rbf (paper §3.2 literally)");
  sa.interface_opt = sub->add_option("--interface", sa.interface,
                                     "Interfaces from the harmonic fields, as `segment --interface`: staircase or "
                                     "level-set (server default: staircase)")
                         ->check(CLI::IsMember({"staircase", "level-set"}));
  sa.rbf_opt = sub->add_option("--rbf-max-points", sa.rbf_max_points,
                               "Cap on RBF boundary control points per region (rbf proposal)");
  sa.smoothing_opt = sub->add_option("--smoothing", sa.smoothing,
                                     "Interface smoothing (§3.3): de, fairing or none (server default: de)");
  sa.min_thickness_opt = sub->add_option("--min-thickness", sa.min_thickness,
                                         "Minimum wall thickness in mm (server default: 1.0)")
                              ->check(cli::finite_number());
}

void add_submit_extraction(CLI::App* sub, SubmitArgs& sa) {
  sa.extraction_opt = sub->add_option("--extraction", sa.extraction,
                                      "Extraction refinement (§3.4): on or off (server default: on)");
  sa.max_splits_opt = sub->add_option("--max-splits", sa.max_splits,
                                      "Most bi-splits extraction may make over the whole job (server default: 16)");
  sa.thin_walls_opt = sub->add_option("--thin-walls", sa.thin_walls,
                                      "The partition's thickness step, as `segment --thin-walls` (server default: on)")
                          ->check(CLI::IsMember({"on", "off"}));
  sa.min_edge_opt = sub->add_option("--min-edge", sa.min_edge,
                                    "Collapse edges the cuts left shorter than this (mm), as `segment --min-edge` "
                                    "(server default: 0.002; 0 keeps them)")
                        ->check(cli::finite_number());
  sa.flips_opt = sub->add_option("--flips", sa.flips,
                                 "Flips inside a part for those collapses, as `segment --flips` (server default: on)")
                     ->check(CLI::IsMember({"on", "off"}));
  sa.trim_opt = sub->add_option("--trim", sa.trim,
                                "Trim a locked part to the hull of its painting before splitting it, as "
                                "`segment --trim` (server default: on)")
                    ->check(CLI::IsMember({"on", "off"}));
  sa.clearance_opt = sub->add_option("--clearance", sa.clearance,
                                     "Fit clearance in mm between neighbouring parts (as `segment --clearance`)")
                         ->check(cli::finite_number());
}

void add_submit_job(CLI::App* sub, SubmitArgs& sa) {
  sa.seed_opt = sub->add_option("--seed", sa.seed, "Seed for anything random (results are deterministic)");
  sa.max_labels_opt = sub->add_option("--max-labels", sa.max_labels, "Refuse more distinct labels than this");
  sub->add_flag("--allow-single-label", sa.allow_single_label,
                "Accept a mesh with one label and get it back as one part (else SINGLE_LABEL: nothing to segment)");
  sub->add_flag("--repair", sa.repair,
                "Let the server repair the input with CGAL before validation (as `segment --repair`)");
  sub->add_option("--label", sa.label, "Client label shown in `jobs list` and the server's logs");
  sub->add_option("--idempotency-key", sa.key,
                  "Submitting again with the same key returns the same job (while it is retained)");
  sub->add_option("--upload-format", sa.upload_format,
                  "auto: a .drc as it is, other inputs as lossless PLY (the result equals `segment`'s); "
                  "drc: convert to Draco (float32 positions); ply: always lossless PLY")
      ->check(CLI::IsMember({"auto", "drc", "ply"}))
      ->capture_default_str();
  sub->add_option("--upload-bits", sa.upload_bits,
                  "With --upload-format drc: Draco position bits, -1 float32, 0 auto (0.5 um), 1..30")
      ->check(CLI::Range(-1, 30))
      ->capture_default_str();
  sub->add_flag("--detach", sa.detach, "Print the job id after the upload and exit (no -o needed)");
  sub->add_flag("-q,--quiet", sa.quiet, "No progress and no summary");
}

}  // namespace

struct RemoteCommands::Args {
  Connection conn;
  SubmitArgs submit;
  JobsArgs jobs;
  CLI::App *submit_cmd = nullptr, *jobs_cmd = nullptr, *list = nullptr, *get = nullptr,
           *watch = nullptr, *cancel = nullptr, *fetch = nullptr;
};

RemoteCommands::RemoteCommands() : args_(std::make_unique<Args>()) {}
RemoteCommands::~RemoteCommands() = default;

void RemoteCommands::add_to(CLI::App& app) {
  Args& g = *args_;
  auto* sub = g.submit_cmd = app.add_subcommand(
      "submit", "Segment on a volseg-server: upload, show progress, write OUTDIR as `segment` does");
  for (auto add : {add_submit_files, add_submit_size, add_submit_methods, add_submit_extraction, add_submit_job})
    add(sub, g.submit);
  add_connection_options(sub, g.conn);
  add_jobs(app);
}

void RemoteCommands::add_jobs(CLI::App& app) {
  Args& g = *args_;
  JobsArgs& ja = g.jobs;
  auto* jobs = g.jobs_cmd = app.add_subcommand("jobs", "Jobs on a volseg-server: list, get, watch, cancel, fetch");
  jobs->require_subcommand(1);
  g.list = jobs->add_subcommand("list", "Jobs in creation order");
  g.list->add_option("--state", ja.states, "Only jobs in this state (repeatable): QUEUED, RUNNING, SUCCEEDED, "
                                           "FAILED, CANCELLED");
  g.list->add_option("--page-size", ja.page_size, "Jobs per request (1..500)")->capture_default_str();
  g.list->add_flag("--all", ja.all, "Follow every page");
  g.list->add_flag("--json", ja.json, "Print JSON");
  g.get = jobs->add_subcommand("get", "One job, with its result or error");
  g.get->add_option("ID", ja.id, "Job id")->required();
  g.get->add_flag("--json", ja.json, "Print JSON (the volseg.v1.Job message)");
  g.watch = jobs->add_subcommand("watch", "Show a job's progress until it ends (exit code as `submit`)");
  g.watch->add_option("ID", ja.id, "Job id")->required();
  g.watch->add_flag("-q,--quiet", ja.quiet, "No progress");
  g.cancel = jobs->add_subcommand("cancel", "Cancel a queued or running job");
  g.cancel->add_option("ID", ja.id, "Job id")->required();
  g.fetch = jobs->add_subcommand("fetch", "Write a finished job's OUTDIR (parts, assembly.3mf, report.json)");
  g.fetch->add_option("ID", ja.id, "Job id")->required();
  g.fetch->add_option("-o,--output", ja.outdir, "Output directory (created)")->required();
  g.fetch->add_option("--format", ja.format, "Part file format (default: the job's)");
  g.fetch->add_flag("--ascii", ja.ascii, "ASCII STL/PLY instead of binary");
  g.fetch->add_flag("-q,--quiet", ja.quiet, "No progress and no summary");
  for (auto* c : {g.list, g.get, g.watch, g.cancel, g.fetch}) add_connection_options(c, g.conn);
}

std::optional<int> RemoteCommands::run() {
  Args& g = *args_;
  if (*g.submit_cmd) return run_submit(g.submit, g.conn);
  if (!*g.jobs_cmd) return std::nullopt;
  ConnectOptions co;
  if (auto rc = connect_options(g.conn, co)) return *rc;
  if (*g.watch) return run_watch(g.jobs, co);
  ServiceClient client(co);
  if (*g.list) return run_list(g.jobs, client);
  if (*g.get) return run_get(g.jobs, client);
  if (*g.cancel) return run_cancel(g.jobs, client);
  if (*g.fetch) return run_fetch(g.jobs, client);
  return 1;
}

}  // namespace volseg::cli
