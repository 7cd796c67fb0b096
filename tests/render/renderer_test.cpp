// Renderer invariants on synthetic scenes: rest identity, seamless loop, crack-free seams,
// motion vectors (closed form and frame prediction), minification filtering, motion blur,
// thread-count independence.
#include <gtest/gtest.h>

#include <array>

#include <cmath>
#include <cstring>
#include <numbers>

#include "dyntex/core/composite.hpp"
#include "dyntex/core/pose.hpp"
#include "dyntex/render/renderer.hpp"
#include "dyntex/render/test_scene.hpp"
#include "dyntex/rig/auto_skeleton.hpp"
#include "dyntex/rig/regions.hpp"

using namespace dyntex;
using namespace dyntex::render;

namespace {

// sRGB display encoding of a linear value (IEC 61966-2-1), for "1/255 in display terms".
double srgb_encode(double v) {
    v = std::clamp(v, 0.0, 1.0);
    return v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1.0 / 2.4) - 0.055;
}

double max_display_diff(const ImageRGBA& a, const ImageRGBA& b) {
    double worst = 0;
    for (std::size_t i = 0; i < a.pixels.size(); ++i) {
        const bool alpha = i % 4 == 3;
        const double d = alpha ? std::abs(a.pixels[i] - b.pixels[i])
                               : std::abs(srgb_encode(a.pixels[i]) - srgb_encode(b.pixels[i]));
        worst = std::max(worst, d);
    }
    return worst;
}

Renderer make(const TestScene& sc, RenderOptions opt = {}) {
    opt.fps = sc.motion.fps;
    auto r = Renderer::create(sc.rig, sc.stack, sc.cards, opt);
    if (!r) ADD_FAILURE() << r.error().to_string();
    return std::move(r).value();
}

double rms(const ImageRGBA& a, const ImageRGBA& b) {
    double s = 0;
    for (std::size_t i = 0; i < a.pixels.size(); ++i) s += (a.pixels[i] - b.pixels[i]) * (a.pixels[i] - b.pixels[i]);
    return std::sqrt(s / a.pixels.size());
}

// A single-bone rig with an opaque layer carded by a regular grid (optionally jittered inside).
struct GridScene {
    RigData rig;
    LayerStack stack;
    CardSet cards;
};
GridScene grid_scene(int W, int H, int img, int cells, double jitter, bool checker) {
    GridScene g;
    g.rig.nodes = {Node{"a", {W / 2.0, H / 2.0}, true}, Node{"b", {W / 2.0, H / 2.0 - 50}, false}};
    Bone b;
    b.from = 0; b.to = 1;
    g.rig.bones = {b};
    g.rig.groups = {PlantGroup{"g"}};
    g.rig.layer_names = {"card"};
    EXPECT_EQ(build_topology(g.rig), "");
    g.stack.canvas_width = W;
    g.stack.canvas_height = H;
    Layer l;
    l.name = "card";
    l.x = (W - img) / 2;
    l.y = (H - img) / 2;
    l.image.width = l.image.height = img;
    l.image.pixels.assign(static_cast<std::size_t>(img) * img * 4, 0.0f);
    for (int y = 0; y < img; ++y)
        for (int x = 0; x < img; ++x) {
            float* p = l.image.at(x, y);
            const float v = checker ? static_cast<float>((x + y) % 2) : 0.25f + 0.5f * x / img;
            p[0] = v; p[1] = v; p[2] = v; p[3] = 1.0f;
        }
    CardMesh m;
    m.layer = 0;
    unsigned s = 12345;
    auto rnd = [&] { s = s * 1103515245u + 12345u; return ((s >> 8) & 0xffff) / 65535.0 - 0.5; };
    for (int j = 0; j <= cells; ++j)
        for (int i = 0; i <= cells; ++i) {
            CardVertex v;
            const bool inner = i > 0 && j > 0 && i < cells && j < cells;
            const double cell = static_cast<double>(img) / cells;
            v.rest = {l.x + i * cell + (inner ? jitter * cell * rnd() : 0), l.y + j * cell + (inner ? jitter * cell * rnd() : 0)};
            v.uv = {(v.rest.x - l.x) / img, (v.rest.y - l.y) / img};
            m.vertices.push_back(v);
        }
    for (int j = 0; j < cells; ++j)
        for (int i = 0; i < cells; ++i) {
            const int a = j * (cells + 1) + i, bb = a + 1, c = a + cells + 1, d = c + 1;
            m.triangles.push_back({a, bb, d});
            m.triangles.push_back({a, d, c});
        }
    g.cards.meshes.push_back(m);
    g.stack.layers.push_back(std::move(l));
    return g;
}

Motion constant_motion(ChannelKind kind, int index, double value) {
    Motion m;
    m.period = 1;
    Channel c;
    c.kind = kind;
    c.index = index;
    c.mean = value;
    m.channels.push_back(c);
    return m;
}

// Root 0 moving along x: x(t) = Re(c e^{i 2 pi t / 1 s}) px.
Motion root_x_motion(std::complex<double> c1) {
    Motion m;
    m.period = 1;
    Channel c;
    c.kind = ChannelKind::RootX;
    c.index = 0;
    c.harmonics = {c1};
    m.channels.push_back(c);
    return m;
}

}  // namespace

TEST(Renderer, RestReproducesTheLayerCompositeExactly) {
    for (bool bg_card : {false, true}) {
        TestSceneOptions o;
        o.background_card = bg_card;
        const TestScene sc = make_swaying_plant(o);
        const Renderer r = make(sc);
        FrameImage f;
        r.render_pose(Pose::rest(sc.rig), f);
        const ImageRGBA ref = composite_layers(sc.stack);
        ASSERT_EQ(f.composite.pixels.size(), ref.pixels.size());
        EXPECT_LT(max_display_diff(f.composite, ref), 1.0 / 255.0) << "background card " << bg_card;
        EXPECT_LT(max_display_diff(f.composite, ref), 1e-4);
        // Each layer image equals its input inside its box, and the input is empty outside it.
        ASSERT_EQ(f.layers.size(), sc.stack.layers.size());
        for (const LayerFrame& lf : f.layers) {
            const Layer& in = sc.stack.layers[lf.layer];
            double worst = 0, outside = 0;
            for (int y = 0; y < in.image.height; ++y)
                for (int x = 0; x < in.image.width; ++x) {
                    const int lx = x + in.x - lf.x, ly = y + in.y - lf.y;
                    const bool inside = lx >= 0 && ly >= 0 && lx < lf.image.width && ly < lf.image.height;
                    for (int c = 0; c < 4; ++c) {
                        const float v = in.image.at(x, y)[c];
                        if (inside) worst = std::max(worst, std::abs(double(v - lf.image.at(lx, ly)[c])));
                        else outside = std::max(outside, std::abs(double(v)));
                    }
                }
            EXPECT_LT(worst, 1e-5) << lf.name;
            EXPECT_EQ(outside, 0.0) << lf.name;
        }
    }
}

// Blend modes on flat colours, against the closed forms (premultiplied, W3C separable): a paper
// (0.8, 0.6, 0.4) under an ink L = (0.25, 0.125, 0.5) at alpha 0.5. Multiply L(1 - a_C) +
// C(1 - a_L) + LC = (0.6, 0.375, 0.4); screen L + C - LC = (0.85, 0.65, 0.7); add L + C =
// (1.05, 0.725, 0.9); normal L + (1 - a_L) C = (0.65, 0.425, 0.7); the other separable modes by
// hand below. Alpha composites as over (1).
// composite_layers (the rest reference, by the general straight-colour form) agrees everywhere.
TEST(Renderer, BlendModesFollowTheirClosedForms) {
    const std::pair<BlendMode, std::array<float, 3>> cases[] = {{BlendMode::Normal, {0.65f, 0.425f, 0.7f}},
                                                                {BlendMode::Multiply, {0.6f, 0.375f, 0.4f}},
                                                                {BlendMode::Screen, {0.85f, 0.65f, 0.7f}},
                                                                {BlendMode::Add, {1.05f, 0.725f, 0.9f}},
                                                                // Over an opaque paper C = 0.5 cb + 0.5 B(cb, cs),
                                                                // cs = L / 0.5 = (0.5, 0.25, 1):
                                                                {BlendMode::Darken, {0.65f, 0.425f, 0.4f}},
                                                                {BlendMode::Lighten, {0.8f, 0.6f, 0.7f}},
                                                                {BlendMode::Overlay, {0.8f, 0.5f, 0.6f}},
                                                                {BlendMode::HardLight, {0.8f, 0.45f, 0.7f}},
                                                                // B = 0.8, 0.6 - 0.5 0.6 0.4, sqrt(0.4)
                                                                {BlendMode::SoftLight, {0.8f, 0.54f, 0.516228f}},
                                                                {BlendMode::ColorDodge, {0.9f, 0.7f, 0.7f}},
                                                                {BlendMode::ColorBurn, {0.7f, 0.3f, 0.4f}},
                                                                {BlendMode::LinearBurn, {0.55f, 0.3f, 0.4f}},
                                                                {BlendMode::Difference, {0.55f, 0.475f, 0.5f}},
                                                                {BlendMode::Exclusion, {0.65f, 0.575f, 0.5f}},
                                                                {BlendMode::Subtract, {0.55f, 0.475f, 0.2f}},
                                                                // B = 1 - 0.2, 1 - 0.4 / 0.5, 1 (cs = 1)
                                                                {BlendMode::VividLight, {0.8f, 0.4f, 0.7f}},
                                                                {BlendMode::LinearLight, {0.8f, 0.35f, 0.7f}},
                                                                {BlendMode::PinLight, {0.8f, 0.55f, 0.7f}},
                                                                {BlendMode::HardMix, {0.9f, 0.3f, 0.7f}},
                                                                {BlendMode::Divide, {0.9f, 0.8f, 0.4f}},
                                                                // Non-separable: Lum(cb) = 0.638, Lum(cs) = 0.4075,
                                                                // Sat(cb) = 0.4, Sat(cs) = 0.75. Hue: SetSat(cs, 0.4) =
                                                                // (0.1333, 0, 0.4), SetLum to 0.638 = (0.6873, 0.554, 0.954)
                                                                {BlendMode::Hue, {0.743667f, 0.577f, 0.677f}},
                                                                // SetSat(cb, 0.75) = (0.75, 0.375, 0), + 0.19175
                                                                {BlendMode::Saturation, {0.870875f, 0.583375f, 0.295875f}},
                                                                // cs + 0.2305 = (0.7305, 0.4805, 1.2305), clipped
                                                                // towards Lum by (1 - 0.638) / (1.2305 - 0.638)
                                                                {BlendMode::Color, {0.747257f, 0.570886f, 0.7f}},
                                                                {BlendMode::Luminosity, {0.68475f, 0.48475f, 0.28475f}},  // cb - 0.2305
                                                                {BlendMode::DarkerColor, {0.65f, 0.425f, 0.7f}},   // B = cs
                                                                {BlendMode::LighterColor, {0.8f, 0.6f, 0.4f}}};  // B = cb
    for (const auto& [mode, want] : cases) {
        LayerStack st;
        st.canvas_width = st.canvas_height = 16;
        auto flat = [](const std::string& name, int x, int y, int n, std::array<float, 4> premult) {
            Layer l;
            l.name = name;
            l.x = x, l.y = y;
            l.image.width = l.image.height = n;
            for (int i = 0; i < n * n; ++i) l.image.pixels.insert(l.image.pixels.end(), premult.begin(), premult.end());
            return l;
        };
        st.layers.push_back(flat("paper", 0, 0, 16, {0.8f, 0.6f, 0.4f, 1.0f}));
        st.layers.push_back(flat("ink", 4, 4, 8, {0.25f, 0.125f, 0.5f, 0.5f}));
        st.layers[1].blend = mode;
        RigData rig;
        ASSERT_EQ(build_topology(rig), "");
        RenderOptions ro;
        auto r = Renderer::create(rig, st, CardSet{}, ro);
        ASSERT_TRUE(r) << r.error().to_string();
        FrameImage f;
        r->render_pose(Pose::rest(rig), f);
        const float* in = f.composite.at(8, 8);
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(in[c], want[static_cast<std::size_t>(c)], 1e-6) << blend_mode_name(mode) << " " << c;
        EXPECT_NEAR(in[3], 1.0f, 1e-6);
        const float* out = f.composite.at(1, 1);
        EXPECT_NEAR(out[0], 0.8f, 1e-6);
        const ImageRGBA ref = composite_layers(st);
        for (std::size_t i = 0; i < ref.pixels.size(); ++i) EXPECT_NEAR(f.composite.pixels[i], ref.pixels[i], 1e-6) << i;
        ASSERT_EQ(f.layers.size(), 2u);
        EXPECT_EQ(f.layers[1].blend, mode);
        // A motion-blurred frame (the mean of sharp frames at the shutter's samples) composites by the same modes.
        RenderOptions blur = ro;
        blur.shutter_angle_deg = 180;
        blur.blur_samples = 4;
        auto rb = Renderer::create(rig, st, CardSet{}, blur);
        ASSERT_TRUE(rb) << rb.error().to_string();
        Motion still;
        still.period = 1;
        const FrameImage fb = rb->render(still, 0.0);
        for (int c = 0; c < 4; ++c) EXPECT_NEAR(fb.composite.at(8, 8)[c], in[c], 1e-6) << blend_mode_name(mode) << " blur " << c;
    }
}

TEST(Renderer, LoopIsSeamless) {
    const TestScene sc = make_swaying_plant({});
    const Renderer r = make(sc);
    const double t0 = 0.3;
    const FrameImage a = r.render(sc.motion, t0), b = r.render(sc.motion, t0 + sc.motion.period);
    EXPECT_LT(rms(a.composite, b.composite), 1e-6);
    const FrameImage c = r.render(sc.motion, t0 + 0.25 * sc.motion.period);
    EXPECT_GT(rms(a.composite, c.composite), 1e-3);  // it does move
    // Under motion blur too: the shutter's samples about t + period are those about t, for a
    // shutter centred on the frame, opening at it and one whose samples cross the loop's start.
    for (const double offset : {0.0, 1.0}) {
        RenderOptions blur;
        blur.shutter_angle_deg = 270;
        blur.shutter_offset = offset;
        const Renderer rb = make(sc, blur);
        for (const double t : {t0, 0.0}) {
            const FrameImage ba = rb.render(sc.motion, t), bb = rb.render(sc.motion, t + sc.motion.period);
            EXPECT_LT(rms(ba.composite, bb.composite), 1e-6) << "offset " << offset << " t " << t;
            EXPECT_LT(rms(ba.composite, r.render(sc.motion, t).composite), 0.5 * rms(a.composite, c.composite))
                << "offset " << offset << " t " << t;  // a blur, not another loop time
            EXPECT_GT(rms(ba.composite, r.render(sc.motion, t).composite), 1e-5) << "the blur shows";
        }
    }
}

TEST(Renderer, SharedEdgesHaveNoCracksAndNoDoubleCover) {
    // A jittered 16x16-cell grid card of an opaque layer, rotated 0.3 rad about the bone's root:
    // every pixel well inside the card must have alpha exactly 1, none above 1.
    const int W = 300, H = 300;
    const GridScene g = grid_scene(W, H, 160, 16, 0.35, false);
    auto r = Renderer::create(g.rig, g.stack, g.cards, {});
    ASSERT_TRUE(r) << r.error().to_string();
    const double angle = 0.3;
    const Motion m = constant_motion(ChannelKind::BoneAngle, 0, angle);
    const FrameImage f = r->render(m, 0.0);
    const double cx = W / 2.0, cy = H / 2.0, c = std::cos(angle), s = std::sin(angle);
    int inner = 0, partial = 0;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const float a = f.composite.at(x, y)[3];
            EXPECT_LE(a, 1.0f + 1e-5f);
            // Back to the card's rest frame (rotation about the root, the card's centre).
            const double dx = x + 0.5 - cx, dy = y + 0.5 - cy;
            const double rx = c * dx + s * dy, ry = -s * dx + c * dy;
            if (std::abs(rx) < 78 && std::abs(ry) < 78) {
                ++inner;
                // A crack would lose at least 1/16 of the coverage; bilinear rounding is ~1e-7.
                ASSERT_NEAR(a, 1.0f, 1e-5f) << "crack at " << x << "," << y;
            }
            if (a > 0 && a < 1) ++partial;
        }
    EXPECT_GT(inner, 20000);
    EXPECT_GT(partial, 400);  // the outline is anti-aliased
}

TEST(Renderer, MotionVectorsMatchAClosedFormTranslation) {
    // Root x(t) = 20 cos(2 pi t): forward at t = x(t + 1/fps) - x(t), backward = x(t - 1/fps) - x(t).
    GridScene g = grid_scene(200, 200, 80, 4, 0.0, false);
    RenderOptions opt;
    opt.fps = 24;
    auto r = Renderer::create(g.rig, g.stack, g.cards, opt);
    ASSERT_TRUE(r);
    const Motion m = root_x_motion({20, 0});
    const double t = 0.1;
    auto x = [](double tt) { return 20 * std::cos(2 * std::numbers::pi * tt); };
    const FrameImage f = r->render(m, t);
    const float* fw = &f.forward[(100 * 200 + 100) * 2];
    const float* bw = &f.backward[(100 * 200 + 100) * 2];
    EXPECT_NEAR(fw[0], x(t + 1 / 24.0) - x(t), 1e-4);
    EXPECT_NEAR(fw[1], 0.0, 1e-5);
    EXPECT_NEAR(bw[0], x(t - 1 / 24.0) - x(t), 1e-4);
    EXPECT_LT(fw[0], 0);  // moving left (x decreasing) at t = 0.1
    // Where nothing is drawn the vectors are zero.
    EXPECT_EQ(f.forward[0], 0.0f);
}

// Bilinear lookup of a premultiplied image at canvas point (x, y), clamped at the border.
void lookup(const ImageRGBA& im, double x, double y, float* out) {
    x -= 0.5;
    y -= 0.5;
    const int i = static_cast<int>(std::floor(x)), j = static_cast<int>(std::floor(y));
    const double a = x - i, b = y - j;
    for (int c = 0; c < 4; ++c) out[c] = 0;
    for (int k = 0; k < 4; ++k) {
        const int tx = std::clamp(i + (k & 1), 0, im.width - 1), ty = std::clamp(j + (k >> 1), 0, im.height - 1);
        const double w = ((k & 1) ? a : 1 - a) * ((k >> 1) ? b : 1 - b);
        for (int c = 0; c < 4; ++c) out[c] += static_cast<float>(w * im.at(tx, ty)[c]);
    }
}

TEST(Renderer, MotionVectorsPredictTheNextFrame) {
    // Frame f warped onto f+1 along the vectors must match f+1 at least twice as well (RMS) as f
    // itself does. pred(q) = f(q + backward_{f+1}(q)): where a surface is visible in both frames
    // this is where frame f's forward vectors carry it (checked: forward_f(q + backward_{f+1}(q))
    // = -backward_{f+1}(q)). Pixels failing that forward/backward check are disocclusions, which
    // no single-picture warp can predict; they are left out of both RMS and must stay rare.
    TestSceneOptions o;
    o.width = 320;
    o.height = 240;
    o.amplitude_rad = 0.2;
    o.stem_half_width = 14;
    o.stems = 3;
    o.leaf_stems = 2;
    const TestScene sc = make_swaying_plant(o);
    const Renderer r = make(sc);
    const double dt = 1.0 / sc.motion.fps;
    for (double t : {0.1, 0.6, 1.3}) {
        const FrameImage f0 = r.render(sc.motion, t), f1 = r.render(sc.motion, t + dt);
        const int W = f0.width, H = f0.height;
        double still = 0, warped = 0, moving = 0;
        long used = 0, occluded = 0;
        for (int y = 0; y < H; ++y)
            for (int x = 0; x < W; ++x) {
                const std::size_t i = static_cast<std::size_t>(y) * W + x;
                const double bx = f1.backward[i * 2], by = f1.backward[i * 2 + 1];
                const double px = x + 0.5 + bx, py = y + 0.5 + by;
                const int ix = std::clamp(static_cast<int>(px), 0, W - 1), iy = std::clamp(static_cast<int>(py), 0, H - 1);
                const std::size_t j = static_cast<std::size_t>(iy) * W + ix;
                if (std::hypot(f0.forward[j * 2] + bx, f0.forward[j * 2 + 1] + by) > 0.5) { ++occluded; continue; }
                float pred[4];
                lookup(f0.composite, px, py, pred);
                for (int c = 0; c < 4; ++c) {
                    const double truth = f1.composite.pixels[i * 4 + c];
                    still += std::pow(f0.composite.pixels[i * 4 + c] - truth, 2);
                    warped += std::pow(pred[c] - truth, 2);
                }
                if (std::hypot(bx, by) > 0.5) ++moving;
                ++used;
            }
        EXPECT_GT(moving, 2000) << "the test scene must move";
        EXPECT_LT(occluded, 0.25 * moving) << "disocclusions must stay a minority of the moving pixels";
        still = std::sqrt(still / used);
        warped = std::sqrt(warped / used);
        EXPECT_GT(still, 1e-3);
        EXPECT_LT(warped, 0.5 * still) << "t=" << t << " moving " << moving << " occluded " << occluded << " still " << still << " warped " << warped;
    }
}

TEST(Renderer, MinifiedTexturesAreFiltered) {
    // A 1-texel checkerboard shrunk to a quarter: every pixel should come out near its mean 0.5.
    GridScene g = grid_scene(200, 200, 160, 4, 0.0, true);
    auto r = Renderer::create(g.rig, g.stack, g.cards, {});
    ASSERT_TRUE(r);
    const FrameImage f = r->render(constant_motion(ChannelKind::RootScale, 0, 0.25), 0.0);
    double worst = 0;
    for (int y = 90; y < 110; ++y)
        for (int x = 90; x < 110; ++x) worst = std::max(worst, std::abs(f.composite.at(x, y)[0] - 0.5));
    EXPECT_LT(worst, 0.05);
}

TEST(Renderer, MotionBlurSpreadsAMovingEdgeOverTheShutter) {
    // Root x(t) = 40 sin(2 pi t / 1 s) at t = 0: 40*2*pi/24 = 10.5 px/frame; a 180 degree shutter
    // smears each vertical edge over ~5.2 px.
    GridScene g = grid_scene(200, 100, 60, 2, 0.0, false);
    RenderOptions opt;
    opt.fps = 24;
    opt.shutter_angle_deg = 180;
    opt.blur_samples = 32;
    auto r = Renderer::create(g.rig, g.stack, g.cards, opt);
    ASSERT_TRUE(r);
    const Motion m = root_x_motion({0, -40});  // Re(-40i e^{iwt}) = 40 sin(wt)
    const FrameImage f = r->render(m, 0.0);
    int ramp = 0;
    for (int x = 0; x < 200; ++x) {
        const float a = f.composite.at(x, 50)[3];
        if (a > 0.02f && a < 0.98f) ++ramp;
    }
    const double smear = 40 * 2 * std::numbers::pi / 24 * 0.5;
    EXPECT_NEAR(ramp, 2 * smear, 3.0);  // two edges
}

TEST(Renderer, ShutterOffsetPlacesTheShutterAboutTheFrameTime) {
    // A card translating rigidly, x(t) = 40 sin(2 pi t / 1 s) px: a blurred frame's alpha
    // centroid along a row is the sharp one's moved by the mean displacement over the samples,
    // t_s = t + (s + 0.5) / S * shutter - shutter / 2 + offset * shutter / 2. At t = 0 the card
    // moves 10.5 px a frame, so a 180 degree shutter that opens at t (offset 1) centres the blur
    // 2.6 px ahead, one that closes at t (offset -1) 2.6 px behind, a centred one on the card.
    GridScene g = grid_scene(200, 100, 60, 2, 0.0, false);
    const Motion m = root_x_motion({0, -40});  // Re(-40i e^{iwt}) = 40 sin(wt)
    auto centroid = [](const FrameImage& f) {
        double sa = 0, sx = 0;
        for (int x = 0; x < f.width; ++x) {
            const double a = f.composite.at(x, 50)[3];
            sa += a;
            sx += a * (x + 0.5);
        }
        return sx / sa;
    };
    RenderOptions sharp_opt;
    sharp_opt.fps = 24;
    auto sharp = Renderer::create(g.rig, g.stack, g.cards, sharp_opt);
    ASSERT_TRUE(sharp);
    const double c0 = centroid(sharp->render(m, 0.0));
    const double shutter = 0.5 / 24;
    for (const double offset : {-1.0, 0.0, 0.5, 1.0}) {
        RenderOptions opt = sharp_opt;
        opt.shutter_angle_deg = 180;
        opt.blur_samples = 16;
        opt.shutter_offset = offset;
        auto r = Renderer::create(g.rig, g.stack, g.cards, opt);
        ASSERT_TRUE(r) << r.error().to_string();
        double mean_dx = 0;
        for (int s = 0; s < 16; ++s)
            mean_dx += 40 * std::sin(2 * std::numbers::pi * ((s + 0.5) / 16 * shutter - 0.5 * shutter + 0.5 * offset * shutter)) / 16;
        EXPECT_NEAR(centroid(r->render(m, 0.0)) - c0, mean_dx, 0.05) << offset;
        if (offset == 1.0) {
            EXPECT_NEAR(mean_dx, 40 * 2 * std::numbers::pi * shutter / 2, 0.02);  // 2.62 px
        }
    }
    RenderOptions bad = sharp_opt;
    bad.shutter_offset = 1.5;
    EXPECT_FALSE(Renderer::create(g.rig, g.stack, g.cards, bad));
}

TEST(Renderer, MotionBlurCompositesEachSampleNotEachLayersMean) {
    // Two layers of one card shape on one bone: a red card exactly over a blue one, moving
    // together. In a sharp frame the blue card shows only at the anti-aliased edges, where the
    // red lets (1 - c) of the blue's c through. The blurred frame is the mean of the sharp frames
    // at the shutter's samples, so the blue shows no more than there. Blurring each layer first
    // and compositing the means would let the blue show through the red's blurred edge:
    // (1 - a) a of it, a quarter where the red's mean alpha a is one half. With an odd number of
    // samples the middle one is at t, and its frame gives the vectors too (drawn once).
    for (const int samples : {8, 7}) {
    SCOPED_TRACE(samples);
    GridScene g = grid_scene(200, 100, 60, 2, 0.0, false);
    Layer top = g.stack.layers[0];
    top.name = "top";
    for (std::size_t i = 0; i < top.image.pixels.size(); i += 4) {
        g.stack.layers[0].image.pixels[i + 0] = 0.0f;  // the bottom card: blue
        g.stack.layers[0].image.pixels[i + 1] = 0.0f;
        g.stack.layers[0].image.pixels[i + 2] = 1.0f;
        top.image.pixels[i + 0] = 1.0f;  // the top card: red
        top.image.pixels[i + 1] = 0.0f;
        top.image.pixels[i + 2] = 0.0f;
    }
    g.stack.layers.push_back(top);
    g.rig.layer_names.push_back("top");
    CardMesh m = g.cards.meshes[0];
    m.layer = 1;
    g.cards.meshes.push_back(m);
    RenderOptions opt;
    opt.fps = 24;
    opt.shutter_angle_deg = 180;
    opt.blur_samples = samples;
    opt.layer_images = true;
    opt.motion_vectors = true;
    auto r = Renderer::create(g.rig, g.stack, g.cards, opt);
    ASSERT_TRUE(r) << r.error().to_string();
    const Motion m1 = root_x_motion({0, -40});  // 10.5 px a frame at t = 0
    const FrameImage f = r->render(m1, 0.0);

    // The sharp frames at the sample times (t + (s + 0.5) / samples of the shutter, centred on t).
    RenderOptions sharp_opt = opt;
    sharp_opt.shutter_angle_deg = 0;
    auto sharp = Renderer::create(g.rig, g.stack, g.cards, sharp_opt);
    ASSERT_TRUE(sharp);
    std::vector<double> mean(f.composite.pixels.size(), 0.0);
    std::vector<double> top_mean(static_cast<std::size_t>(f.width) * f.height * 4, 0.0);
    float sharp_blue = 0.0f;
    const double shutter = 0.5 / 24;
    for (int s = 0; s < samples; ++s) {
        const FrameImage fs = sharp->render(m1, (s + 0.5) / samples * shutter - 0.5 * shutter);
        for (std::size_t i = 0; i < mean.size(); ++i) mean[i] += fs.composite.pixels[i] / samples;
        for (std::size_t i = 0; i < mean.size(); i += 4) sharp_blue = std::max(sharp_blue, fs.composite.pixels[i + 2]);
        const LayerFrame& lt = fs.layers[1];
        for (int y = 0; y < lt.image.height; ++y)
            for (int x = 0; x < lt.image.width; ++x)
                for (int c = 0; c < 4; ++c)
                    top_mean[(static_cast<std::size_t>(y + lt.y) * f.width + (x + lt.x)) * 4 + c] += lt.image.at(x, y)[c] / samples;
    }
    int ramp = 0;
    float worst_blue = 0.0f;
    for (int y = 0; y < f.height; ++y)
        for (int x = 0; x < f.width; ++x) {
            const float* p = f.composite.at(x, y);
            worst_blue = std::max(worst_blue, p[2]);
            if (y == 50 && p[3] > 0.02f && p[3] < 0.98f) ++ramp;
        }
    EXPECT_GT(ramp, 8);  // the edges are blurred
    EXPECT_LE(worst_blue, sharp_blue + 1e-6f);
    EXPECT_LT(worst_blue, 0.1f);

    // The blurred frame is the mean of the sharp ones; a layer part the mean of the sharp parts
    // (over the union of their boxes).
    double worst = 0, worst_part = 0;
    for (std::size_t i = 0; i < mean.size(); ++i) worst = std::max(worst, std::abs(mean[i] - f.composite.pixels[i]));
    const LayerFrame& bt = f.layers[1];
    for (int y = 0; y < f.height; ++y)
        for (int x = 0; x < f.width; ++x)
            for (int c = 0; c < 4; ++c) {
                const bool in = x >= bt.x && y >= bt.y && x < bt.x + bt.image.width && y < bt.y + bt.image.height;
                const double v = in ? bt.image.at(x - bt.x, y - bt.y)[c] : 0.0;
                worst_part = std::max(worst_part, std::abs(v - top_mean[(static_cast<std::size_t>(y) * f.width + x) * 4 + c]));
            }
    EXPECT_LT(worst, 1e-6);
    EXPECT_LT(worst_part, 1e-6);
    // The vectors are the sharp frame's at t.
    const FrameImage ft = sharp->render(m1, 0.0);
    ASSERT_EQ(ft.forward.size(), f.forward.size());
    EXPECT_EQ(std::memcmp(ft.forward.data(), f.forward.data(), f.forward.size() * sizeof(float)), 0);
    EXPECT_EQ(std::memcmp(ft.backward.data(), f.backward.data(), f.backward.size() * sizeof(float)), 0);
    // So are the layer parts' (each over the part's union box, zero outside the sharp part).
    for (std::size_t l = 0; l < f.layers.size(); ++l) {
        const LayerFrame& b = f.layers[l];
        const LayerFrame& s = ft.layers[l];
        ASSERT_FALSE(b.forward.empty());
        for (int y = 0; y < b.image.height; ++y)
            for (int x = 0; x < b.image.width; ++x) {
                const int sx = x + b.x - s.x, sy = y + b.y - s.y;
                const bool in = sx >= 0 && sy >= 0 && sx < s.image.width && sy < s.image.height;
                const std::size_t bi = static_cast<std::size_t>(y) * b.image.width + x;
                const std::size_t si = in ? static_cast<std::size_t>(sy) * s.image.width + sx : 0;
                for (int c = 0; c < 2; ++c) {
                    ASSERT_EQ(b.forward[bi * 2 + c], in ? s.forward[si * 2 + c] : 0.0f) << l << " " << x << "," << y;
                    ASSERT_EQ(b.backward[bi * 2 + c], in ? s.backward[si * 2 + c] : 0.0f) << l << " " << x << "," << y;
                }
            }
    }
    }
}

TEST(Renderer, FramesDoNotDependOnTheThreadCount) {
    const TestScene sc = make_swaying_plant({});
    const Renderer r = make(sc);
    auto run = [&](int threads) {
        std::vector<std::vector<float>> out(6);
        Status s = render_frames(
            r, sc.motion, 6, [&](long i) { return i / sc.motion.fps; },
            [&](long i, const FrameImage& f) {
                out[i] = f.composite.pixels;
                out[i].insert(out[i].end(), f.forward.begin(), f.forward.end());
                return Status{};
            },
            threads);
        EXPECT_TRUE(s);
        return out;
    };
    const auto a = run(1), b = run(3);
    for (std::size_t i = 0; i < a.size(); ++i) {
        ASSERT_EQ(a[i].size(), b[i].size());
        EXPECT_EQ(std::memcmp(a[i].data(), b[i].data(), a[i].size() * sizeof(float)), 0) << "frame " << i;
    }
}

TEST(Renderer, CompositeOnlyFramesEqualTheCompositeOfFullFrames) {
    // Without vectors, layer images or blur the renderer takes a one-pass path; its composite
    // must be the same bytes as the full path's, frame after frame (buffers reused).
    const TestScene sc = make_swaying_plant({});
    RenderOptions lean;
    lean.layer_images = false;
    lean.motion_vectors = false;
    const Renderer full = make(sc), quick = make(sc, lean);
    FrameImage a, b;
    for (double t : {0.0, 0.3, 0.7, 0.3, 1.1}) {
        full.render_into(sc.motion, t, a);
        quick.render_into(sc.motion, t, b);
        ASSERT_EQ(a.composite.pixels.size(), b.composite.pixels.size());
        EXPECT_EQ(std::memcmp(a.composite.pixels.data(), b.composite.pixels.data(), a.composite.pixels.size() * sizeof(float)), 0)
            << "t=" << t;
        EXPECT_TRUE(b.forward.empty());
    }
}

TEST(Renderer, TiledMovingLayersEqualTheStillLayerPath) {
    // A moving layer (bound to a bone) is drawn screen tile by screen tile, finalised and
    // composited per tile; a still layer (no bone) is drawn once at create() into its own box by
    // the general accumulator and composited from it. At rest both must give the same bytes.
    // The rest positions are rotated (and, second, shrunk) against the uv, so pixels are sampled
    // bilinearly (and trilinearly), across a transparent band and anti-aliased outlines.
    for (double scale : {1.0, 0.6}) {
        GridScene moving = grid_scene(240, 200, 120, 12, 0.3, false);
        Layer& l = moving.stack.layers[0];
        for (int y = 40; y < 70; ++y)
            for (int x = 0; x < l.image.width; ++x) std::fill_n(l.image.at(x, y), 4, 0.0f);
        const glm::dvec2 c(120.3, 100.1);
        const double a = 0.37;
        for (CardVertex& v : moving.cards.meshes[0].vertices) {
            const glm::dvec2 d = v.rest - c;
            v.rest = c + scale * glm::dvec2(std::cos(a) * d.x - std::sin(a) * d.y, std::sin(a) * d.x + std::cos(a) * d.y);
            v.bones = {0, -1, -1, -1};
            v.weights = {1, 0, 0, 0};
        }
        GridScene still = moving;
        for (CardVertex& v : still.cards.meshes[0].vertices) v.weights = {0, 0, 0, 0};
        for (bool full : {false, true}) {
            RenderOptions opt;
            opt.layer_images = full;
            opt.motion_vectors = full;
            auto rm = Renderer::create(moving.rig, moving.stack, moving.cards, opt);
            auto rs = Renderer::create(still.rig, still.stack, still.cards, opt);
            ASSERT_TRUE(rm && rs);
            FrameImage fm, fs;
            const Motion rest = constant_motion(ChannelKind::BoneAngle, 0, 0.0);
            rm->render_into(rest, 0.0, fm);
            rs->render_into(rest, 0.0, fs);
            ASSERT_EQ(fm.composite.pixels.size(), fs.composite.pixels.size());
            EXPECT_EQ(std::memcmp(fm.composite.pixels.data(), fs.composite.pixels.data(), fm.composite.pixels.size() * sizeof(float)), 0)
                << "scale " << scale << " full " << full;
            double alpha = 0;
            for (std::size_t i = 3; i < fm.composite.pixels.size(); i += 4) alpha += fm.composite.pixels[i];
            EXPECT_GT(alpha, 0.5 * 120 * 120 * scale * scale);  // the card is drawn
            if (!full) continue;
            ASSERT_EQ(fm.layers.size(), 1u);
            ASSERT_EQ(fs.layers.size(), 1u);
            EXPECT_EQ(fm.layers[0].x, fs.layers[0].x);
            EXPECT_EQ(fm.layers[0].y, fs.layers[0].y);
            ASSERT_EQ(fm.layers[0].image.pixels.size(), fs.layers[0].image.pixels.size());
            EXPECT_EQ(std::memcmp(fm.layers[0].image.pixels.data(), fs.layers[0].image.pixels.data(),
                                  fm.layers[0].image.pixels.size() * sizeof(float)), 0);
            for (const auto* v : {&fm.forward, &fm.backward, &fm.layers[0].forward, &fm.layers[0].backward})
                for (float x : *v) ASSERT_EQ(x, 0.0f);  // at rest nothing moves
        }
    }
}

TEST(Renderer, BandedFramesEqualTheGeneralPathInMotion) {
    // A frame's moving layers are drawn band by band (16 rows), each band's triangles set up and
    // sorted by tile, its outline flags marked in a band-sized map; a still layer is drawn once at
    // create() by the canvas accumulators. A swaying plant at a strongly bent pose, its layers'
    // cards split into two meshes each (more outline) and shifted partly off the canvas, against
    // the same scene with every card vertex placed where that pose puts it and bound to no bone:
    // both must give the same bytes, composite and layer images.
    TestSceneOptions o;
    o.amplitude_rad = 0.5;
    o.background_card = true;
    TestScene sc = make_swaying_plant(o);
    CardSet split;
    for (const CardMesh& m : sc.cards.meshes) {
        CardMesh a = m, b = m;
        a.triangles.clear();
        b.triangles.clear();
        for (std::size_t t = 0; t < m.triangles.size(); ++t) (t % 3 == 0 ? b : a).triangles.push_back(m.triangles[t]);
        for (CardMesh* h : {&a, &b}) {
            for (CardVertex& v : h->vertices) v.rest.x -= 60;  // off the canvas's left edge
            split.meshes.push_back(*h);
        }
    }
    sc.cards = split;
    const Pose pose = sc.motion.evaluate(0.37 * sc.motion.period, sc.rig.bones.size(), sc.rig.nodes.size());
    const std::vector<glm::dmat3> m = bone_skinning_matrices(sc.rig, pose);
    CardSet placed = sc.cards;
    for (CardMesh& mesh : placed.meshes) {
        std::vector<glm::dvec2> p;
        skin_vertices(mesh, m, p);
        for (std::size_t v = 0; v < p.size(); ++v) {
            mesh.vertices[v].rest = p[v];
            mesh.vertices[v].weights = {0, 0, 0, 0};
        }
    }
    RenderOptions opt;
    opt.motion_vectors = false;
    auto moving = Renderer::create(sc.rig, sc.stack, sc.cards, opt);
    auto still = Renderer::create(sc.rig, sc.stack, placed, opt);
    ASSERT_TRUE(moving && still);
    FrameImage fm, fs;
    moving->render_pose(pose, fm);
    still->render_pose(Pose::rest(sc.rig), fs);
    ASSERT_EQ(fm.composite.pixels.size(), fs.composite.pixels.size());
    EXPECT_EQ(std::memcmp(fm.composite.pixels.data(), fs.composite.pixels.data(), fm.composite.pixels.size() * sizeof(float)), 0);
    ASSERT_EQ(fm.layers.size(), fs.layers.size());
    for (std::size_t l = 0; l < fm.layers.size(); ++l) {
        EXPECT_EQ(fm.layers[l].x, fs.layers[l].x);
        EXPECT_EQ(fm.layers[l].y, fs.layers[l].y);
        ASSERT_EQ(fm.layers[l].image.pixels.size(), fs.layers[l].image.pixels.size()) << fm.layers[l].name;
        EXPECT_EQ(std::memcmp(fm.layers[l].image.pixels.data(), fs.layers[l].image.pixels.data(),
                              fm.layers[l].image.pixels.size() * sizeof(float)), 0)
            << fm.layers[l].name;
    }
    // The scene does move and reach past the edge: the posed frame differs from the rest one.
    FrameImage rest;
    moving->render_pose(Pose::rest(sc.rig), rest);
    EXPECT_GT(rms(rest.composite, fm.composite), 1e-3);
    EXPECT_GT(fm.layers.size(), 2u);
}

TEST(Renderer, StaleOutlineFlagsAreNeverReused) {
    // Outline flags carry a per-draw stamp (1..255; the thread's flag map is cleared when it
    // wraps); a frame takes one stamp for each band (16 rows) of each moving layer. A frame of
    // a card whose triangles share no edges (flags all over it), then n frames of a tiny card
    // elsewhere (one stamp each), then a frame of the first card's scene: for some n its stamps
    // are those of the flag-covered frame, and without the clear it would take the old flags
    // for its own and sample 16-fold where the centre rule holds. Its bytes must equal the same
    // frame rendered first, for every n (a step of 4 stamps is finer than a frame's ~10).
    // A checker texture on cards whose positions are jittered against their uv: every
    // triangle maps the texture differently, so the two coverage rules give different sums.
    GridScene g = grid_scene(200, 200, 120, 12, 0.0, true);
    for (CardVertex& v : g.cards.meshes[0].vertices) v.rest += glm::dvec2(1.3 * std::sin(0.7 * v.rest.y), 1.1 * std::cos(0.9 * v.rest.x));
    GridScene shattered = g;
    CardMesh& m = shattered.cards.meshes[0];
    CardMesh split = m;
    split.vertices.clear();
    split.triangles.clear();
    for (const auto& t : m.triangles) {
        const int base = static_cast<int>(split.vertices.size());
        for (int c : t) split.vertices.push_back(m.vertices[static_cast<std::size_t>(c)]);
        split.triangles.push_back({base, base + 1, base + 2});
    }
    m = split;
    const GridScene tiny = grid_scene(20, 20, 8, 2, 0.0, false);  // flags in the map's first rows
    RenderOptions lean;
    lean.layer_images = false;
    lean.motion_vectors = false;
    auto r = Renderer::create(g.rig, g.stack, g.cards, lean);
    auto flagged = Renderer::create(shattered.rig, shattered.stack, shattered.cards, lean);
    auto small = Renderer::create(tiny.rig, tiny.stack, tiny.cards, lean);
    ASSERT_TRUE(r && flagged && small);
    const Motion turn = constant_motion(ChannelKind::BoneAngle, 0, 0.2);
    FrameImage a, b;
    r->render_into(turn, 0.0, a);
    const std::vector<float> first = a.composite.pixels;
    for (int n = 0; n < 256; n += 4) {
        flagged->render_into(turn, 0.0, b);
        for (int i = 0; i < n; ++i) small->render_into(turn, 0.0, b);
        r->render_into(turn, 0.0, a);
        ASSERT_EQ(a.composite.pixels.size(), first.size());
        ASSERT_EQ(std::memcmp(a.composite.pixels.data(), first.data(), first.size() * sizeof(float)), 0) << "n = " << n;
    }
}

TEST(Renderer, RejectsMeshesThatDoNotFit) {
    TestScene sc = make_swaying_plant({});
    sc.cards.meshes[0].layer = 99;
    auto r = Renderer::create(sc.rig, sc.stack, sc.cards, {});
    ASSERT_FALSE(r);
    EXPECT_NE(r.error().where.find("card mesh 0"), std::string::npos);
    sc = make_swaying_plant({});
    sc.cards.meshes[0].triangles[0][1] = 100000;
    auto r2 = Renderer::create(sc.rig, sc.stack, sc.cards, {});
    ASSERT_FALSE(r2);
    EXPECT_NE(r2.error().message.find("vertex 100000"), std::string::npos);
}

TEST(Renderer, OverlappingCardsKeepAnAntiAliasedEdgeOpaque) {
    // Two cards of one layer over the same 4x4 px: card A maps the opaque blue texels 0..3,
    // card B the texels 4..7, whose first column is a half-transparent green edge and the rest
    // transparent. A over B (either order) is opaque: the pixel must not be paled by B's
    // transparent texels counting as coverage. Colour: alpha-weighted (0, .5, 1) / 1.5.
    GridScene g = grid_scene(8, 4, 4, 1, 0.0, false);
    Layer& l = g.stack.layers[0];
    l.x = 0; l.y = 0;
    l.image.width = 8; l.image.height = 4;
    l.image.pixels.assign(8 * 4 * 4, 0.0f);
    for (int y = 0; y < 4; ++y) {
        for (int x = 0; x < 4; ++x) { float* p = l.image.at(x, y); p[2] = 1; p[3] = 1; }
        float* e = l.image.at(4, y); e[1] = 0.5f; e[3] = 0.5f;
    }
    g.cards.meshes.clear();
    for (double u0 : {0.0, 0.5}) {
        CardMesh m;
        m.layer = 0;
        const glm::dvec2 corners[4] = {{0, 0}, {4, 0}, {4, 4}, {0, 4}};
        for (const auto& c : corners) {
            CardVertex v;
            v.rest = c;
            v.uv = {u0 + c.x / 8.0, c.y / 4.0};
            v.bones = {0, -1, -1, -1};
            v.weights = {1, 0, 0, 0};
            m.vertices.push_back(v);
        }
        m.triangles = {{0, 1, 2}, {0, 2, 3}};
        g.cards.meshes.push_back(m);
    }
    RenderOptions opt;
    opt.motion_vectors = false;
    auto r = Renderer::create(g.rig, g.stack, g.cards, opt);
    ASSERT_TRUE(r) << r.error().to_string();
    FrameImage f;
    r->render_pose(Pose::rest(g.rig), f);
    for (int y = 0; y < 4; ++y)
        for (int x = 0; x < 4; ++x) {
            const float* p = f.composite.at(x, y);
            EXPECT_NEAR(p[3], 1.0f, 1e-6) << x << "," << y;
            const float green = x == 0 ? 0.5f / 1.5f : 0.0f, blue = x == 0 ? 1.0f / 1.5f : 1.0f;
            EXPECT_NEAR(p[1], green, 1e-6) << x << "," << y;
            EXPECT_NEAR(p[2], blue, 1e-6) << x << "," << y;
        }
    // Outside the cards nothing is drawn.
    EXPECT_EQ(f.composite.at(5, 1)[3], 0.0f);
}

// A clipping mask (shading painted over a base, clipped to it) has no skeleton of its own: it is
// drawn on its base's cards, so at any pose it stays inside the base. A curved stem with a soft
// right edge; "shade" covers the canvas (a bigger image than the stem's), and "band" only the
// stem's upper half; both hold the stem's alpha, as the PSD reader's clip gives them.
TEST(Renderer, ClippingMasksMoveWithTheirBase) {
    const int W = 96, H = 128;
    auto make_stack = [&](bool linked) {
        LayerStack s;
        s.canvas_width = W;
        s.canvas_height = H;
        Layer stem;
        stem.name = "stem";
        stem.x = 40; stem.y = 8;
        stem.image.width = 14; stem.image.height = 112;
        stem.image.pixels.assign(14 * 112 * 4, 0.0f);
        for (int y = 0; y < 112; ++y)
            for (int x = 0; x < 14; ++x) {
                const float a = x < 12 ? 1.0f : (x == 12 ? 0.5f : 0.0f);
                float* p = stem.image.at(x, y);
                p[0] = 0.2f * a; p[1] = 0.6f * a; p[2] = 0.1f * a; p[3] = a;
            }
        s.layers.push_back(stem);
        for (const char* name : {"shade", "band"}) {
            Layer l;
            l.name = name;
            l.image.width = W; l.image.height = H;
            l.image.pixels.assign(static_cast<std::size_t>(W) * H * 4, 0.0f);
            for (int y = 0; y < H; ++y)
                for (int x = 0; x < W; ++x) {
                    const int bx = x - stem.x, by = y - stem.y;
                    const bool own = std::string(name) == "shade" || (by >= 0 && by < 56);
                    if (!own || bx < 0 || by < 0 || bx >= 14 || by >= 112) continue;
                    const float a = stem.image.at(bx, by)[3];
                    float* p = l.image.at(x, y);
                    p[0] = 0.9f * a; p[3] = a;
                }
            l.clip_base = linked ? 0 : -1;
            s.layers.push_back(l);
        }
        return s;
    };
    struct Drawn {
        std::vector<std::vector<float>> alpha;  // per layer, canvas-sized
    };
    auto draw = [&](bool linked, bool rest, std::vector<AutoSkeletonLayerReport>* rep) {
        const LayerStack stack = make_stack(linked);
        AutoSkeletonOptions ao;
        ao.bone_length_px = 16;
        auto rig = auto_skeleton(stack, ao, rep);
        EXPECT_TRUE(rig) << rig.error().to_string();
        auto cards = build_cards(*rig, stack, RegionOptions{});
        EXPECT_TRUE(cards) << cards.error().to_string();
        RenderOptions opt;
        opt.motion_vectors = false;
        auto r = Renderer::create(*rig, stack, *cards, opt);
        EXPECT_TRUE(r) << r.error().to_string();
        Pose pose = Pose::rest(*rig);
        if (!rest)
            for (std::size_t b = 0; b < pose.bone_angle.size(); ++b) pose.bone_angle[b] = 0.05 * static_cast<double>(b + 1);
        FrameImage f;
        r->render_pose(pose, f);
        Drawn d;
        d.alpha.assign(3, std::vector<float>(static_cast<std::size_t>(W) * H, 0.0f));
        for (const LayerFrame& lf : f.layers)
            for (int y = 0; y < lf.image.height; ++y)
                for (int x = 0; x < lf.image.width; ++x)
                    d.alpha[static_cast<std::size_t>(lf.layer)][static_cast<std::size_t>(lf.y + y) * W + lf.x + x] =
                        lf.image.at(x, y)[3];
        return std::make_pair(d, stack);
    };
    std::vector<AutoSkeletonLayerReport> rep;
    const auto [bent, stack] = draw(true, false, &rep);
    ASSERT_EQ(rep.size(), 3u);
    EXPECT_TRUE(rep[0].rigged);
    for (int k : {1, 2}) {
        EXPECT_FALSE(rep[static_cast<std::size_t>(k)].rigged);
        EXPECT_NE(rep[static_cast<std::size_t>(k)].skipped_because.find("clipped to 'stem'"), std::string::npos);
    }
    // The shade covers all of the stem: its drawn alpha is the stem's (to float rounding: the two
    // images' texel coordinates differ by the offset of their boxes).
    float shade_diff = 0;
    for (std::size_t i = 0; i < bent.alpha[1].size(); ++i) shade_diff = std::max(shade_diff, std::abs(bent.alpha[1][i] - bent.alpha[0][i]));
    EXPECT_LE(shade_diff, 1e-6f);
    // The band never leaves the stem, and it does show.
    float band_max = 0, worst = 0;
    for (std::size_t i = 0; i < bent.alpha[2].size(); ++i) {
        band_max = std::max(band_max, bent.alpha[2][i]);
        worst = std::max(worst, bent.alpha[2][i] - bent.alpha[0][i]);
    }
    EXPECT_GT(band_max, 0.99f);
    // (Its cards lack the stem's lower half, so its cut edge is anti-aliased by 16 samples where
    // the stem's interior edge is decided at pixel centres: a few 1e-5 apart at most.)
    EXPECT_LE(worst, 1e-4f);
    // At rest each clipped layer is its own image.
    const auto [rest, unused] = draw(true, true, nullptr);
    for (int k : {1, 2})
        for (int y = 0; y < H; ++y)
            for (int x = 0; x < W; ++x)
                ASSERT_NEAR(rest.alpha[static_cast<std::size_t>(k)][static_cast<std::size_t>(y) * W + x],
                            stack.layers[static_cast<std::size_t>(k)].image.at(x, y)[3], 1e-6) << k << " " << x << "," << y;
    // Unlinked (each thinned into bones of its own), the same pose tears the band off the stem.
    const auto [apart, unused2] = draw(false, false, nullptr);
    float off = 0;
    for (std::size_t i = 0; i < apart.alpha[2].size(); ++i) off = std::max(off, apart.alpha[2][i] - apart.alpha[0][i]);
    EXPECT_GT(off, 0.5f);
}

// Two scenes' frames at 0.3 of the loop, in the banded frame or (blur) the motion-blur path.
static std::pair<FrameImage, FrameImage> frames_of(const TestScene& a, const TestScene& b, bool blur) {
    RenderOptions opt;
    if (blur) { opt.shutter_angle_deg = 180; opt.blur_samples = 3; }
    const Renderer ra = make(a, opt), rb = make(b, opt);
    return {ra.render(a.motion, 0.3 * a.motion.period), rb.render(b.motion, 0.3 * b.motion.period)};
}

// Canvas pixels whose 3x3 neighbourhood is all opaque paint of `in` and none of `out` (no card
// edge, no bilinear mix): where a rest render equals a closed form of the two layers' texels.
static std::vector<std::array<int, 2>> inside_of_and_clear_of(const Layer& in, const Layer& out, int W, int H) {
    auto alpha_of = [](const Layer& l, int x, int y) {
        const int lx = x - l.x, ly = y - l.y;
        if (lx < 0 || ly < 0 || lx >= l.image.width || ly >= l.image.height) return 0.0f;
        return l.image.at(lx, ly)[3];
    };
    std::vector<std::array<int, 2>> px;
    for (int y = 1; y + 1 < H; ++y)
        for (int x = 1; x + 1 < W; ++x) {
            bool inner = true;
            for (int dy = -1; dy <= 1 && inner; ++dy)
                for (int dx = -1; dx <= 1 && inner; ++dx)
                    inner = alpha_of(in, x + dx, y + dy) >= 1.0f && alpha_of(out, x + dx, y + dy) <= 0.0f;
            if (inner) px.push_back({x, y});
        }
    return px;
}

// A faded group (LayerGroup) fades as one picture: its layers composite among themselves, and
// the result replaces the backdrop by the group's share, C = C_below + g (C - C_below).
TEST(Renderer, FadedGroupsFadeAsOnePicture) {
    TestSceneOptions o;
    o.amplitude_rad = 0.3;
    const TestScene base = make_swaying_plant(o);
    ASSERT_EQ(base.stack.layers.size(), 3u);  // background, culm, leaf
    const float g = 0.5f;
    // The group over background and culm; their opacities include its fade, as the PSD reader
    // gives them. The leaf stays out of it, on top.
    TestScene grouped = base;
    grouped.stack.groups.push_back({"ground", 0, 1, g});
    for (int l : {0, 1}) grouped.stack.layers[static_cast<std::size_t>(l)].opacity = g;
    // Each layer faded on its own (what dyntex did before): the background shows through the culm.
    TestScene apart = grouped;
    apart.stack.groups.clear();

    // At rest: the composite of the layer images, which differs from fading each layer apart.
    const Renderer rg = make(grouped), ra = make(apart);
    FrameImage fg, fa;
    rg.render_pose(Pose::rest(grouped.rig), fg);
    ra.render_pose(Pose::rest(apart.rig), fa);
    const ImageRGBA ref = composite_layers(grouped.stack);
    EXPECT_LT(max_display_diff(fg.composite, ref), 1.0 / 255);
    EXPECT_GT(max_display_diff(fa.composite, ref), 10.0 / 255);
    // Closed form where the opaque culm covers the background and no leaf is: C = g culm, with
    // nothing of the background in it.
    const Layer& culm = base.stack.layers[1];
    const auto inner = inside_of_and_clear_of(culm, base.stack.layers[2], o.width, o.height);
    EXPECT_GT(inner.size(), 20u);
    for (const auto& [x, y] : inner) {
        const float* c = culm.image.at(x - culm.x, y - culm.y);
        for (int ch = 0; ch < 4; ++ch) EXPECT_NEAR(fg.composite.at(x, y)[ch], g * c[ch], 1e-5) << x << "," << y;
    }
    // Layer parts are each layer alone, faded by its group (its opacity), as before.
    ASSERT_EQ(fg.layers.size(), 3u);
    for (std::size_t l = 0; l < 3; ++l) {
        ASSERT_EQ(fg.layers[l].image.pixels.size(), fa.layers[l].image.pixels.size());
        for (std::size_t i = 0; i < fg.layers[l].image.pixels.size(); ++i)
            ASSERT_NEAR(fg.layers[l].image.pixels[i], fa.layers[l].image.pixels[i], 1e-6) << l;
    }

    // In motion, in the banded frame and in the motion-blur path: a group of one moving layer
    // (over the others) is that layer faded by the group, composite and vectors; a group of the
    // whole stack (over nothing) is the unfaded frame times g.
    for (const bool blur : {false, true})
        for (const int first : {0, 2}) {
            TestScene one = base, faded = base;
            one.stack.groups.push_back({"one", first, 2, g});
            for (int l = first; l <= 2; ++l) one.stack.layers[static_cast<std::size_t>(l)].opacity = g;
            faded.stack.layers[2].opacity = g;
            const auto [f1, f2] = frames_of(one, faded, blur);
            if (first == 2) {
                EXPECT_LT(rms(f1.composite, f2.composite), 1e-6) << blur;
                double dv = 0;
                for (std::size_t i = 0; i < f1.forward.size(); ++i)
                    dv = std::max(dv, static_cast<double>(std::abs(f1.forward[i] - f2.forward[i]) + std::abs(f1.backward[i] - f2.backward[i])));
                EXPECT_LT(dv, 1e-4) << blur;
            } else {
                // The whole stack in one group over nothing: the unfaded frame times g.
                const FrameImage f3 = frames_of(base, base, blur).first;
                double d = 0;
                for (std::size_t i = 0; i < f1.composite.pixels.size(); ++i)
                    d = std::max(d, static_cast<double>(std::abs(f1.composite.pixels[i] - g * f3.composite.pixels[i])));
                EXPECT_LT(d, 1e-5) << blur;
                // Vectors: the moving layers' share is scaled by g like all of the frame, so their
                // mean is the unfaded one, except where that share falls below the floor under
                // which a pixel has no vector (1e-6: the faint fringe of a transparent texel).
                double dv = 0;
                int zeroed = 0;
                for (std::size_t i = 0; i < f1.forward.size(); ++i) {
                    if (f1.forward[i] == 0.0f && f3.forward[i] != 0.0f) { ++zeroed; continue; }
                    dv = std::max(dv, static_cast<double>(std::abs(f1.forward[i] - f3.forward[i])));
                }
                EXPECT_LT(dv, 1e-3) << blur;
                EXPECT_LT(zeroed, static_cast<int>(f1.forward.size() / 1000)) << blur;
            }
        }
}

// An isolated group (a PSD group with a blend mode other than pass through) composites its
// layers onto transparency, then combines the result with what is below by its own mode.
TEST(Renderer, IsolatedGroupsBlendAsOnePicture) {
    TestSceneOptions o;
    o.amplitude_rad = 0.3;
    const TestScene base = make_swaying_plant(o);
    ASSERT_EQ(base.stack.layers.size(), 3u);  // background, culm, leaf
    // Culm and leaf, normal layers, in a multiply group: where the opaque culm is, the
    // background times the culm.
    TestScene grouped = base;
    grouped.stack.groups.push_back({"shadow", 1, 2, 1.0f, true, BlendMode::Multiply});
    const Renderer rg = make(grouped);
    FrameImage f;
    rg.render_pose(Pose::rest(grouped.rig), f);
    const ImageRGBA ref = composite_layers(grouped.stack);
    EXPECT_LT(max_display_diff(f.composite, ref), 1.0 / 255);
    const Layer& bg = base.stack.layers[0];
    const Layer& culm = base.stack.layers[1];
    const auto inner = inside_of_and_clear_of(culm, base.stack.layers[2], o.width, o.height);
    EXPECT_GT(inner.size(), 20u);
    for (const auto& [x, y] : inner) {
        const float* c = culm.image.at(x - culm.x, y - culm.y);
        const float* b = bg.image.at(x - bg.x, y - bg.y);
        for (int ch = 0; ch < 3; ++ch) EXPECT_NEAR(f.composite.at(x, y)[ch], c[ch] * b[ch], 1e-5) << x << "," << y;
    }
    // Without isolation the culm would be drawn normally, over the background.
    TestScene plain = base;
    const Renderer rp = make(plain);
    FrameImage fp;
    rp.render_pose(Pose::rest(plain.rig), fp);
    EXPECT_GT(max_display_diff(fp.composite, f.composite), 10.0 / 255);

    // In motion (banded frame and motion-blur path): an isolated group of one moving layer, with
    // a mode and an opacity, is that layer with that mode and opacity, composite and vectors.
    for (const bool blur : {false, true})
        for (const BlendMode mode : {BlendMode::Normal, BlendMode::Screen}) {
            TestScene one = base, layer = base;
            one.stack.groups.push_back({"one", 2, 2, 0.6f, true, mode});
            one.stack.layers[2].opacity = 0.6f;
            layer.stack.layers[2].opacity = 0.6f;
            layer.stack.layers[2].blend = mode;
            const auto [f1, f2] = frames_of(one, layer, blur);
            double d = 0, dv = 0;
            for (std::size_t i = 0; i < f1.composite.pixels.size(); ++i)
                d = std::max(d, static_cast<double>(std::abs(f1.composite.pixels[i] - f2.composite.pixels[i])));
            for (std::size_t i = 0; i < f1.forward.size(); ++i)
                dv = std::max(dv, static_cast<double>(std::abs(f1.forward[i] - f2.forward[i]) + std::abs(f1.backward[i] - f2.backward[i])));
            EXPECT_LT(d, 1e-5) << blur << " " << blend_mode_name(mode);
            EXPECT_LT(dv, 1e-4) << blur << " " << blend_mode_name(mode);
        }
}

// A proxy render (RenderOptions::scale) is the full frame seen at a smaller size: at 0.5, the
// rest frame of a layer on even pixel bounds is exactly the 2 x 2 box mean of the full one (the
// mip pyramid's next level), and vectors are in the proxy's px, half the full frame's.
TEST(Renderer, ProxyScaleIsTheBoxFilteredFullFrame) {
    GridScene g = grid_scene(200, 200, 80, 4, 0.0, false);
    RenderOptions full_opt, half_opt;
    full_opt.fps = half_opt.fps = 24;
    half_opt.scale = 0.5;
    auto full = Renderer::create(g.rig, g.stack, g.cards, full_opt);
    auto half = Renderer::create(g.rig, g.stack, g.cards, half_opt);
    ASSERT_TRUE(full && half);
    EXPECT_EQ(half->width(), 100);
    EXPECT_EQ(half->height(), 100);
    FrameImage ff, hf;
    full->render_pose(Pose::rest(g.rig), ff);
    half->render_pose(Pose::rest(g.rig), hf);
    ASSERT_EQ(hf.composite.width, 100);
    double worst = 0;
    for (int y = 0; y < 100; ++y)
        for (int x = 0; x < 100; ++x)
            for (int c = 0; c < 4; ++c) {
                const double box = 0.25 * (ff.composite.at(2 * x, 2 * y)[c] + ff.composite.at(2 * x + 1, 2 * y)[c] +
                                           ff.composite.at(2 * x, 2 * y + 1)[c] + ff.composite.at(2 * x + 1, 2 * y + 1)[c]);
                worst = std::max(worst, std::abs(hf.composite.at(x, y)[c] - box));
            }
    EXPECT_LT(worst, 1e-5);
    // The layer's own image and box are in the proxy's px too.
    ASSERT_EQ(hf.layers.size(), 1u);
    EXPECT_EQ(hf.layers[0].x, 30);
    EXPECT_EQ(hf.layers[0].image.width, 40);

    const Motion m = root_x_motion({20, 0});
    const double t = 0.1;
    auto xt = [](double tt) { return 20 * std::cos(2 * std::numbers::pi * tt); };
    const FrameImage moving = half->render(m, t);
    EXPECT_NEAR(moving.forward[(50 * 100 + 50) * 2], 0.5 * (xt(t + 1 / 24.0) - xt(t)), 1e-4);
    EXPECT_NEAR(moving.backward[(50 * 100 + 50) * 2], 0.5 * (xt(t - 1 / 24.0) - xt(t)), 1e-4);

    // Any size rounds to whole px; a scale outside (0, 4] is refused.
    RenderOptions odd;
    odd.scale = 0.333;
    auto third = Renderer::create(g.rig, g.stack, g.cards, odd);
    ASSERT_TRUE(third);
    EXPECT_EQ(third->width(), 67);
    for (const double bad : {0.0, -1.0, 4.5, std::nan("")}) {
        RenderOptions o;
        o.scale = bad;
        auto r = Renderer::create(g.rig, g.stack, g.cards, o);
        ASSERT_FALSE(r) << bad;
        EXPECT_NE(r.error().message.find("scale"), std::string::npos);
    }
}

// Overscan draws what lies past the canvas edge and leaves the canvas as it was: the swaying
// plant on a canvas cut 40 px short at the bottom, with 40 px of overscan, is the plant on its
// whole canvas, moved 40 px right and down (composite and vectors, in the banded and the motion
// blur paths, at full and half size); the cut-off stem bottoms are in the overscan rows.
// The bottom still layer (the painted background) is copied into the frame, not composited,
// with or without overscan (then only over its box, zero around it): the same bytes as "over"
// onto nothing, which a pass-through group of opacity 1 around it forces.
TEST(Renderer, ABackgroundCopiedIntoTheFrameEqualsItComposited) {
    const TestScene scene = make_swaying_plant({});
    ASSERT_TRUE(scene.stack.groups.empty());
    TestScene grouped = scene;
    LayerGroup g;
    g.name = "back";
    g.first = g.last = 0;
    grouped.stack.groups.push_back(g);
    for (const int overscan : {0, 40})
        for (const bool full : {false, true}) {
            RenderOptions o;
            o.fps = 24;
            o.overscan = overscan;
            o.layer_images = o.motion_vectors = full;
            auto a = Renderer::create(scene.rig, scene.stack, scene.cards, o);
            auto b = Renderer::create(grouped.rig, grouped.stack, grouped.cards, o);
            ASSERT_TRUE(a && b);
            const FrameImage fa = a->render(scene.motion, 0.3), fb = b->render(grouped.motion, 0.3);
            ASSERT_EQ(fa.composite.pixels.size(), fb.composite.pixels.size());
            EXPECT_EQ(std::memcmp(fa.composite.pixels.data(), fb.composite.pixels.data(), fa.composite.pixels.size() * 4), 0)
                << overscan << " " << full;
            EXPECT_EQ(fa.forward, fb.forward) << overscan << " " << full;
            double painted = 0;
            for (std::size_t i = 3; i < fa.composite.pixels.size(); i += 4) painted += fa.composite.pixels[i];
            EXPECT_GT(painted, 0.5 * fa.width * fa.height) << "the background is in the frame";
        }
}

TEST(Renderer, OverscanDrawsPastTheCanvasAndLeavesItAsItWas) {
    const TestScene whole = make_swaying_plant({});
    TestScene cut = whole;
    cut.stack.canvas_height = whole.stack.canvas_height - 40;
    for (const double scale : {1.0, 0.5})
        for (const double shutter : {0.0, 180.0}) {
            RenderOptions plain, over;
            plain.fps = over.fps = 24;
            plain.scale = over.scale = scale;
            plain.shutter_angle_deg = over.shutter_angle_deg = shutter;
            over.overscan = 40;
            auto a = Renderer::create(whole.rig, whole.stack, whole.cards, plain);
            auto b = Renderer::create(cut.rig, cut.stack, cut.cards, over);
            ASSERT_TRUE(a && b);
            const int o = static_cast<int>(std::lround(40 * scale));
            EXPECT_EQ(b->overscan(), o);
            EXPECT_EQ(b->width(), a->width() + 2 * o);
            EXPECT_EQ(b->height(), a->height() - o + 2 * o);
            const FrameImage fa = a->render(whole.motion, 0.3), fb = b->render(cut.motion, 0.3);
            EXPECT_EQ(fb.overscan, o);
            double worst = 0, worst_v = 0, outside = 0, below = 0;
            for (int y = 0; y < fb.height; ++y)
                for (int x = 0; x < fb.width; ++x) {
                    const int ax = x - o, ay = y - o;
                    const float* cb = fb.composite.at(x, y);
                    const std::size_t ib = (static_cast<std::size_t>(y) * fb.width + x) * 2;
                    if (ax < 0 || ay < 0 || ax >= fa.width || ay >= fa.height) {
                        outside = std::max(outside, static_cast<double>(cb[3]));
                        continue;
                    }
                    const float* ca = fa.composite.at(ax, ay);
                    const std::size_t ia = (static_cast<std::size_t>(ay) * fa.width + ax) * 2;
                    for (int c = 0; c < 4; ++c) worst = std::max(worst, static_cast<double>(std::abs(ca[c] - cb[c])));
                    for (int c = 0; c < 2; ++c)
                        worst_v = std::max({worst_v, static_cast<double>(std::abs(fa.forward[ia + c] - fb.forward[ib + c])),
                                            static_cast<double>(std::abs(fa.backward[ia + c] - fb.backward[ib + c]))});
                    if (y >= fb.height - o) below = std::max(below, static_cast<double>(cb[3]));
                }
            EXPECT_LT(worst, 1e-5) << scale << " " << shutter;
            EXPECT_LT(worst_v, 1e-4) << scale << " " << shutter;
            EXPECT_EQ(outside, 0.0) << "nothing is painted past the whole canvas";
            EXPECT_GT(below, 0.9) << "the background and stems past the cut canvas are in the overscan";
            // A layer's box counts from the frame's top-left pixel, the overscan's.
            ASSERT_EQ(fa.layers.size(), fb.layers.size());
            for (std::size_t l = 0; l < fa.layers.size(); ++l)
                if (fa.layers[l].image.width > 0 && fa.layers[l].x > 0) {
                    EXPECT_EQ(fb.layers[l].x, fa.layers[l].x + o) << l;
                }
        }
    RenderOptions bad;
    bad.overscan = -1;
    auto r = Renderer::create(whole.rig, whole.stack, whole.cards, bad);
    ASSERT_FALSE(r);
    EXPECT_NE(r.error().message.find("overscan"), std::string::npos);
}

// frame_bytes() (what a frame in flight holds, for how many may render at once) is not below
// the buffers a rendered frame really has, at any time of the loop, and not far above them.
TEST(Renderer, FrameBytesBoundsTheFramesBuffers) {
    const TestScene sc = make_swaying_plant({});
    for (const bool layers : {false, true})
        for (const bool mv : {false, true}) {
            RenderOptions opt;
            opt.layer_images = layers;
            opt.motion_vectors = mv;
            const Renderer r = make(sc, opt);
            const std::size_t estimate = r.frame_bytes();
            std::size_t worst = 0;
            for (int k = 0; k < 8; ++k) {
                const FrameImage f = r.render(sc.motion, k * sc.motion.period / 8);
                std::size_t bytes = (f.composite.pixels.size() + f.forward.size() + f.backward.size()) * sizeof(float);
                for (const LayerFrame& l : f.layers)
                    bytes += (l.image.pixels.size() + l.forward.size() + l.backward.size()) * sizeof(float);
                worst = std::max(worst, bytes);
            }
            EXPECT_GE(estimate, worst) << "layers " << layers << " vectors " << mv;
            EXPECT_LE(estimate, 3 * worst) << "layers " << layers << " vectors " << mv;
        }
}

TEST(Renderer, FramesAtOnceFitTheBudget) {
    EXPECT_EQ(frames_at_once(8, 100, 350), 3);
    EXPECT_EQ(frames_at_once(8, 100, 10), 1);  // never fewer than one
    EXPECT_EQ(frames_at_once(2, 100, 1000000), 2);  // never more than asked
    EXPECT_EQ(frames_at_once(0, 100, 1000), 1);
    EXPECT_EQ(frames_at_once(4, 0, 0), 4);  // nothing to hold: no cap
}
