// ID mattes (render/id_matte.hpp): each layer's share of a pixel, against closed forms of "over"
// and of faded groups, and against the renderer's own composite alpha (the shares must add up to
// it, groups, blend modes and all).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <set>

#include "dyntex/render/id_matte.hpp"
#include "dyntex/render/renderer.hpp"
#include "dyntex/render/test_scene.hpp"

using namespace dyntex;
using namespace dyntex::render;

namespace {

// A 1x1 layer of alpha a at (0, 0).
LayerFrame dot(float a) {
    LayerFrame f;
    f.image.width = f.image.height = 1;
    f.image.pixels = {a, a, a, a};
    return f;
}

std::uint32_t bits(float f) {
    std::uint32_t u = 0;
    std::memcpy(&u, &f, 4);
    return u;
}

}  // namespace

TEST(IdMatte, ClosedFormsOfOverAndOfAFadedGroup) {
    // Layer A (alpha 0.5) under B (0.25): B adds 0.25, A 0.5 x (1 - 0.25).
    const LayerFrame a = dot(0.5f), b = dot(0.25f);
    std::vector<float> out;
    id_mattes(1, 1, {{&a, 1.0f, 1.0f}, {&b, 2.0f, 1.0f}}, {}, 2, out);
    ASSERT_EQ(out.size(), 4u);
    EXPECT_EQ(out[0], 1.0f);
    EXPECT_FLOAT_EQ(out[1], 0.375f);
    EXPECT_EQ(out[2], 2.0f);
    EXPECT_FLOAT_EQ(out[3], 0.25f);
    // B in a group of opacity 0.5 (its part drawn at 0.125): the group keeps the backdrop's alpha
    // and adds half of B's, 0.5 + 0.5 x 0.25 x (1 - 0.5) = 0.5625 in all.
    const LayerFrame bf = dot(0.125f);
    id_mattes(1, 1, {{&a, 1.0f, 1.0f}, {&bf, 2.0f, 0.5f}}, {{1, 1, 0.5f}}, 2, out);
    EXPECT_FLOAT_EQ(out[1], 0.4375f);
    EXPECT_FLOAT_EQ(out[3], 0.125f);
    EXPECT_FLOAT_EQ(out[1] + out[3], 0.5625f);
    // Two layers of one id make one matte; the next rank is then empty.
    id_mattes(1, 1, {{&a, 1.0f, 1.0f}, {&b, 1.0f, 1.0f}}, {}, 2, out);
    EXPECT_EQ(out[0], 1.0f);
    EXPECT_FLOAT_EQ(out[1], 0.625f);
    EXPECT_EQ(out[2], 0.0f);
    EXPECT_EQ(out[3], 0.0f);
    // One rank keeps the largest share; equal shares rank the lower id bits first (half-opaque
    // over opaque: 0.5 each, and 3.0f's bits are below 7.0f's).
    const LayerFrame h = dot(0.5f), o = dot(1.0f);
    id_mattes(1, 1, {{&o, 7.0f, 1.0f}, {&h, 3.0f, 1.0f}}, {}, 1, out);
    ASSERT_EQ(out.size(), 2u);
    EXPECT_EQ(out[0], 3.0f);
    EXPECT_FLOAT_EQ(out[1], 0.5f);
    // Outside every layer: (0, 0).
    LayerFrame off = dot(1.0f);
    off.x = 5;
    id_mattes(1, 1, {{&off, 1.0f, 1.0f}}, {}, 2, out);
    for (float v : out) EXPECT_EQ(v, 0.0f);
}

// In the renderer: in motion, with and without faded and isolated groups (nested too), every
// pixel's shares add up to the frame's alpha, come highest first, and carry only the layers' ids.
TEST(IdMatte, RenderedSharesAddUpToTheFramesAlpha) {
    TestSceneOptions so;
    so.amplitude_rad = 0.3;
    const TestScene base = make_swaying_plant(so);
    ASSERT_EQ(base.stack.layers.size(), 3u);  // background, culm, leaf
    const std::vector<float> ids = {0.5f, 1.5f, -2.5f};
    struct Case {
        const char* name;
        std::vector<LayerGroup> groups;
    };
    const std::vector<Case> cases = {
        {"no group", {}},
        {"faded culm and leaf", {{"g", 1, 2, 0.5f}}},
        {"faded background and culm", {{"g", 0, 1, 0.4f}}},
        {"isolated multiply leaf", {{"g", 2, 2, 0.6f, true, BlendMode::Multiply}}},
        {"nested", {{"outer", 0, 2, 0.7f}, {"inner", 1, 2, 0.5f, true, BlendMode::Screen}}},
    };
    for (const Case& c : cases)
        for (const bool blur : {false, true}) {
            TestScene sc = base;
            sc.stack.groups = c.groups;
            for (std::size_t l = 0; l < 3; ++l) {
                float fade = 1.0f;
                for (const LayerGroup& g : c.groups)
                    if (static_cast<int>(l) >= g.first && static_cast<int>(l) <= g.last) fade *= g.opacity;
                // As the PSD reader gives it, the groups' fades in; the background at 0.6 of its own,
                // so that the frame's alpha is partial everywhere.
                sc.stack.layers[l].opacity = fade * (l == 0 ? 0.6f : 1.0f);
            }
            RenderOptions opt;
            opt.fps = sc.motion.fps;
            opt.layer_images = false;  // made anyway: the shares come from them
            opt.id_matte_ranks = 3;
            opt.layer_ids = ids;
            if (blur) { opt.shutter_angle_deg = 180; opt.blur_samples = 3; }
            auto r = Renderer::create(sc.rig, sc.stack, sc.cards, opt);
            ASSERT_TRUE(r) << r.error().to_string();
            const FrameImage f = r->render(sc.motion, 0.3 * sc.motion.period);
            ASSERT_EQ(f.layers.size(), 3u) << c.name;
            const auto npx = static_cast<std::size_t>(f.width) * f.height;
            ASSERT_EQ(f.id_matte.size(), npx * 6) << c.name;
            double worst = 0;
            std::size_t partial = 0;
            for (std::size_t i = 0; i < npx; ++i) {
                const float* m = &f.id_matte[i * 6];
                float sum = 0;
                for (int k = 0; k < 3; ++k) {
                    sum += m[2 * k + 1];
                    if (m[2 * k + 1] > 0) {
                        ASSERT_TRUE(std::find_if(ids.begin(), ids.end(), [&](float v) { return bits(v) == bits(m[2 * k]); }) !=
                                    ids.end())
                            << c.name << " px " << i;
                    } else {
                        ASSERT_EQ(m[2 * k], 0.0f) << c.name;
                    }
                    if (k > 0) {
                        ASSERT_LE(m[2 * k + 1], m[2 * k - 1]) << c.name << " px " << i;
                    }
                }
                const float A = f.composite.pixels[i * 4 + 3];
                worst = std::max(worst, static_cast<double>(std::abs(sum - A)));
                partial += A > 0.01f && A < 0.99f;
            }
            // With blur the shares are the means of the samples' shares, as the composite is
            // the mean of the samples' composites: they sum to its alpha too.
            EXPECT_LT(worst, 2e-5) << c.name << (blur ? " (blur)" : "");
            EXPECT_GT(partial, 100u) << c.name << ": anti-aliased and transparent pixels are tested";
        }
}

TEST(IdMatte, RendererChecksItsIds) {
    const TestScene sc = make_swaying_plant(TestSceneOptions{});
    RenderOptions opt;
    opt.id_matte_ranks = 6;
    opt.layer_ids = {1.0f};  // the stack has 3 layers
    auto r = Renderer::create(sc.rig, sc.stack, sc.cards, opt);
    ASSERT_FALSE(r);
    EXPECT_NE(r.error().message.find("one id a layer"), std::string::npos) << r.error().to_string();
    opt.layer_ids = {1.0f, 2.0f, 3.0f};
    opt.id_matte_ranks = 17;
    EXPECT_FALSE(Renderer::create(sc.rig, sc.stack, sc.cards, opt));
}
