// fuzz_replay HARNESS PATH...: runs the harness (a VOLSEG_FUZZ_TARGET linked
// into this binary) on every regular file under each PATH (a file or a
// directory, recursively). The saved corpora and crash reproducers run this
// way as ctests in the normal build, without libFuzzer. A broken property
// aborts; a clean run prints how many files each harness saw.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "harness.h"

namespace volseg::fuzz {
namespace {

std::map<std::string, HarnessFn>& table() {
  static std::map<std::string, HarnessFn> t;
  return t;
}

std::vector<std::filesystem::path> files_under(const std::filesystem::path& p) {
  std::vector<std::filesystem::path> out;
  if (std::filesystem::is_regular_file(p)) return {p};
  if (!std::filesystem::is_directory(p)) return out;
  for (const auto& e : std::filesystem::recursive_directory_iterator(p))
    if (e.is_regular_file()) out.push_back(e.path());
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace

Registration::Registration(const char* name, HarnessFn fn) { table()[name] = fn; }

}  // namespace volseg::fuzz

int main(int argc, char** argv) {
  using volseg::fuzz::table;
  if (argc < 3) {
    std::fprintf(stderr, "usage: fuzz_replay HARNESS PATH...\nharnesses:");
    for (const auto& [name, fn] : table()) std::fprintf(stderr, " %s", name.c_str());
    std::fprintf(stderr, "\n");
    return 2;
  }
  const auto it = table().find(argv[1]);
  if (it == table().end()) {
    std::fprintf(stderr, "fuzz_replay: no harness '%s'\n", argv[1]);
    return 2;
  }
  size_t files = 0;
  for (int i = 2; i < argc; ++i) {
    if (!std::filesystem::exists(argv[i])) {
      std::fprintf(stderr, "fuzz_replay: %s does not exist\n", argv[i]);
      return 2;
    }
    for (const auto& path : volseg::fuzz::files_under(argv[i])) {
      std::ifstream in(path, std::ios::binary);
      std::stringstream ss;
      ss << in.rdbuf();
      const std::string bytes = ss.str();
      std::fprintf(stderr, "%s\n", path.c_str());
      it->second(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
      ++files;
    }
  }
  std::printf("fuzz_replay %s: %zu files, no property broken\n", argv[1], files);
  return files > 0 ? 0 : 1;
}
