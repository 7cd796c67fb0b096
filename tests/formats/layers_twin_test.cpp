// Issue 5, "Must hold": each bundled example's PSD and its PNG-manifest twin (what "Export Layers
// to Files" gives) read through dyntex's own readers give the same layers: names, order, canvas
// offsets, sizes, visibility, opacity, and pixels within 1/255.
//
// Pixels are compared in sRGB-encoded 8-bit terms (the art's own encoding, so "1/255" means one
// code value of the file), through the inverse of the load conversion (to_srgb_texture_rgba8):
//  - alpha within 1 code value everywhere;
//  - straight colour within 1 code value where alpha >= 16/255 (below that, 8-bit straight colour
//    is not recoverable from premultiplied float: one step of premultiplied colour spans many
//    straight codes);
//  - everywhere, premultiplied encoded colour (code * alpha) within 1 code value, so nearly clear
//    pixels cannot hide a wrong colour that would show in a composite.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "dyntex/formats/colour.hpp"
#include "dyntex/formats/layer_stack_io.hpp"
#include "bundled_colour.hpp"

using namespace dyntex;
namespace fs = std::filesystem;

namespace {

const ColourConfig& cc() { return test::bundled_colour_config(); }

class LayersTwin : public ::testing::TestWithParam<const char*> {};

TEST_P(LayersTwin, PsdAndManifestGiveTheSameLayers) {
    const std::string name = GetParam();
    const fs::path dir = fs::path(DYNTEX_SOURCE_DIR) / "pipeline_examples" / name;
    const LayerReadOptions opt;  // sRGB - Texture art into ACEScg, transparent background
    auto psd = read_psd((dir / (name + ".psd")).string(), cc(), opt);
    ASSERT_TRUE(psd.is_ok()) << psd.error().to_string();
    auto man = read_layer_manifest((dir / "layers" / "manifest.json").string(), cc(), opt);
    ASSERT_TRUE(man.is_ok()) << man.error().to_string();

    EXPECT_EQ(psd->canvas_width, man->canvas_width);
    EXPECT_EQ(psd->canvas_height, man->canvas_height);
    EXPECT_EQ(psd->working_space, man->working_space);
    ASSERT_EQ(psd->layers.size(), man->layers.size());
    ASSERT_GE(psd->layers.size(), 3u);  // every example has a background and at least two more

    for (std::size_t i = 0; i < psd->layers.size(); ++i) {
        const Layer& a = psd->layers[i];
        const Layer& b = man->layers[i];
        SCOPED_TRACE(name + " layer " + std::to_string(i) + " '" + a.name + "'");
        EXPECT_EQ(a.name, b.name);
        EXPECT_EQ(a.group_path, b.group_path);
        EXPECT_EQ(a.x, b.x);
        EXPECT_EQ(a.y, b.y);
        EXPECT_EQ(a.visible, b.visible);
        EXPECT_NEAR(a.opacity, b.opacity, 1.0 / 255);
        ASSERT_EQ(a.image.width, b.image.width);
        ASSERT_EQ(a.image.height, b.image.height);
        ASSERT_GT(a.image.width, 0);

        std::vector<unsigned char> ea, eb;
        ASSERT_TRUE(cc().to_srgb_texture_rgba8(a.image, psd->working_space, ea).is_ok());
        ASSERT_TRUE(cc().to_srgb_texture_rgba8(b.image, man->working_space, eb).is_ok());
        ASSERT_EQ(ea.size(), eb.size());
        int worst_alpha = 0, worst_colour = 0;
        double worst_premult = 0;
        long opaque = 0;
        for (std::size_t p = 0; p < ea.size(); p += 4) {
            worst_alpha = std::max(worst_alpha, std::abs(ea[p + 3] - eb[p + 3]));
            if (ea[p + 3] > 0) ++opaque;
            for (int c = 0; c < 3; ++c) {
                if (ea[p + 3] >= 16 && eb[p + 3] >= 16)
                    worst_colour = std::max(worst_colour, std::abs(ea[p + c] - eb[p + c]));
                const double pa = ea[p + c] * (ea[p + 3] / 255.0), pb = eb[p + c] * (eb[p + 3] / 255.0);
                worst_premult = std::max(worst_premult, std::abs(pa - pb));
            }
        }
        EXPECT_LE(worst_alpha, 1);
        EXPECT_LE(worst_colour, 1);
        EXPECT_LE(worst_premult, 1.0 + 1e-9);
        EXPECT_GT(opaque, 0) << "an example layer with no painted pixel: the comparison would be empty";
    }
}

INSTANTIATE_TEST_SUITE_P(BundledExamples, LayersTwin, ::testing::Values("grass", "bamboo", "person"),
                         [](const ::testing::TestParamInfo<const char*>& p) { return std::string(p.param); });

}  // namespace
