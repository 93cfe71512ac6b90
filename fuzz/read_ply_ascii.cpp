// read_mesh_from_memory as read_ply_ascii (seeds: corpus/read_ply_ascii/).
#include "harness.h"
#include "support.h"

VOLSEG_FUZZ_TARGET(read_ply_ascii) { return volseg::fuzz::fuzz_read(data, size, volseg::MeshFormat::kPly); }
