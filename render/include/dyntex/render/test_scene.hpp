#pragma once
// A synthetic swaying plant for the render tests and the benchmark: a static background, and
// stems (chains of bones) painted on one or two layers, each with a strip card mesh around
// its stems and a periodic Fourier motion. Everything is deterministic in the seed.
#include <string>

#include "dyntex/core/card_mesh.hpp"
#include "dyntex/core/image.hpp"
#include "dyntex/core/motion.hpp"
#include "dyntex/core/rig.hpp"

namespace dyntex::render {

struct TestSceneOptions {
    int width = 320;            ///< px, canvas
    int height = 240;           ///< px
    int stems = 4;              ///< stems on the "culm" layer
    int bones_per_stem = 6;
    int leaf_stems = 3;         ///< thinner stems on a "leaf" layer above (0 = no such layer)
    double stem_half_width = 5; ///< px
    double amplitude_rad = 0.08;  ///< world rotation of a stem's tip bone at the swing's extreme
    double period = 2.0;        ///< s
    double fps = 24.0;
    bool background = true;     ///< a textured "background" layer with no card (stays still)
    bool background_card = false;  ///< give the background a card mesh whose vertices have no bone
    unsigned seed = 1;
};

struct TestScene {
    RigData rig;          ///< topology built
    LayerStack stack;     ///< premultiplied linear float
    CardSet cards;
    Motion motion;        ///< periodic, Fourier channels
};

TestScene make_swaying_plant(const TestSceneOptions& options);

}  // namespace dyntex::render
