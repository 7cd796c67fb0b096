// dyntex_make_examples OUTDIR: regenerates the bundled examples (grass, bamboo, person) under
// OUTDIR, byte for byte the same every run (fixed seeds, own PRNG, no clocks, no threads).
#include <cstdio>
#include <string>

#include "dyntex/core/rig.hpp"
#include "output.hpp"

int main(int argc, char** argv) {
    const bool overwrite_shots = argc == 3 && std::string(argv[1]) == "--overwrite-shots";
    if (argc != 2 && !overwrite_shots) {
        std::fprintf(stderr, "usage: dyntex_make_examples [--overwrite-shots] OUTDIR   (e.g. pipeline_examples)\n");
        return 2;
    }
    const char* outdir = argv[argc - 1];
    using namespace dyntex::examples;
    for (Example (*make)() : {make_grass, make_bamboo, make_person}) {
        Example ex = make();
        if (const std::string err = dyntex::build_topology(ex.rig); !err.empty()) {
            std::fprintf(stderr, "dyntex_make_examples: %s: bad rig: %s\n", ex.name.c_str(), err.c_str());
            return 1;
        }
        if (dyntex::Status s = write_example(ex, outdir, overwrite_shots); !s) {
            std::fprintf(stderr, "dyntex_make_examples: %s\n", s.error().to_string().c_str());
            return 1;
        }
        std::printf("%s: %zu layers, %zu nodes, %zu bones\n", ex.name.c_str(), ex.layers.size(), ex.rig.nodes.size(), ex.rig.bones.size());
    }
    return 0;
}
