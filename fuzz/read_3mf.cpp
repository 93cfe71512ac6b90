// read_mesh_from_memory as read_3mf (seeds: corpus/read_3mf/).
#include "harness.h"
#include "support.h"

VOLSEG_FUZZ_TARGET(read_3mf) { return volseg::fuzz::fuzz_read(data, size, volseg::MeshFormat::k3mf); }
