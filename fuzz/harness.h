// One fuzz harness = one function from bytes to a verdict, written once and
// built two ways:
//   - with -DVOLSEG_LIBFUZZER (the clang fuzz build, scripts/fuzz.sh): the
//     function becomes LLVMFuzzerTestOneInput of its own fuzzer binary;
//   - without it (the normal g++ build): it registers itself by name in the
//     table that fuzz_replay (replay_main.cpp) runs over the saved corpus and
//     every crash reproducer, as a ctest.
// A harness returns 0; a broken property (a reader's result that is not a
// well-formed mesh, an error without a message) aborts through fuzz_fail, so
// that libFuzzer saves the input and the replay test fails.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace volseg::fuzz {

using HarnessFn = int (*)(const uint8_t* data, size_t size);

// Registers `fn` under `name` for fuzz_replay (normal build only).
struct Registration {
  Registration(const char* name, HarnessFn fn);
};

// Prints "fuzz property broken: <what>" to stderr and aborts.
[[noreturn]] void fuzz_fail(const std::string& what);

}  // namespace volseg::fuzz

#ifdef VOLSEG_LIBFUZZER
#define VOLSEG_FUZZ_TARGET(name)                                                           \
  static int volseg_fuzz_##name(const uint8_t* data, size_t size);                         \
  extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {                \
    return volseg_fuzz_##name(data, size);                                                 \
  }                                                                                        \
  static int volseg_fuzz_##name(const uint8_t* data, size_t size)
#else
#define VOLSEG_FUZZ_TARGET(name)                                                           \
  static int volseg_fuzz_##name(const uint8_t* data, size_t size);                         \
  static const ::volseg::fuzz::Registration volseg_fuzz_registration_##name(               \
      #name, volseg_fuzz_##name);                                                          \
  static int volseg_fuzz_##name(const uint8_t* data, size_t size)
#endif
