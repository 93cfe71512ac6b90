// read_mesh_from_memory as read_draco (seeds: corpus/read_draco/).
#include "harness.h"
#include "support.h"

VOLSEG_FUZZ_TARGET(read_draco) { return volseg::fuzz::fuzz_read(data, size, volseg::MeshFormat::kDraco); }
