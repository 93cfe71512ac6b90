// read_mesh_from_memory as read_stl_binary (seeds: corpus/read_stl_binary/).
#include "harness.h"
#include "support.h"

VOLSEG_FUZZ_TARGET(read_stl_binary) { return volseg::fuzz::fuzz_read(data, size, volseg::MeshFormat::kStl); }
