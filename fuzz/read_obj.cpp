// read_mesh_from_memory as read_obj (seeds: corpus/read_obj/).
#include "harness.h"
#include "support.h"

VOLSEG_FUZZ_TARGET(read_obj) { return volseg::fuzz::fuzz_read(data, size, volseg::MeshFormat::kObj); }
