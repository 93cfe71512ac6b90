// read_mesh_from_memory as read_off (seeds: corpus/read_off/).
#include "harness.h"
#include "support.h"

VOLSEG_FUZZ_TARGET(read_off) { return volseg::fuzz::fuzz_read(data, size, volseg::MeshFormat::kOff); }
