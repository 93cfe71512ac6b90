// read_mesh_from_memory as read_stl_ascii (seeds: corpus/read_stl_ascii/).
#include "harness.h"
#include "support.h"

VOLSEG_FUZZ_TARGET(read_stl_ascii) { return volseg::fuzz::fuzz_read(data, size, volseg::MeshFormat::kStl); }
