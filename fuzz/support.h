// What every reader harness checks, whatever the bytes: a result is a
// well-formed mesh, a refusal is an input error with a message.
#pragma once

#include <cstddef>
#include <cstdint>

#include "volseg/io.h"

namespace volseg::fuzz {

// read_mesh_from_memory(bytes, format) under small limits, then the checks
// below; aborts (fuzz_fail) when one does not hold.
int fuzz_read(const uint8_t* data, size_t size, MeshFormat format);

// Indices in range, one label per face, a sorted palette with exactly the used
// labels, at least one triangle.
void check_mesh(const AttributedMesh& mesh, const char* who);

// An input error (is_input_error) with a message.
void check_refusal(const Error& e, const char* who);

}  // namespace volseg::fuzz
