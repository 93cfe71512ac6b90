// read_mesh_from_memory as read_ply_binary (seeds: corpus/read_ply_binary/).
#include "harness.h"
#include "support.h"

VOLSEG_FUZZ_TARGET(read_ply_binary) { return volseg::fuzz::fuzz_read(data, size, volseg::MeshFormat::kPly); }
