// The render key (render_key.hpp, plate_render_key): equal for the same inputs, different when
// anything that reaches a plate's bytes changes, so --skip-existing never keeps another render's
// plate; and blind to what does not (the frame number, a channel's name).
#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "dyntex/formats/plate_writer.hpp"
#include "dyntex/render/render_key.hpp"
#include "dyntex/render/test_scene.hpp"

using namespace dyntex;
using namespace dyntex::render;

TEST(RenderKey, ChangesWithEveryInputThatReachesAFrame) {
    const TestScene sc = make_swaying_plant({});
    const RenderOptions opt;
    const std::uint64_t base = input_key(sc.rig, sc.stack, sc.cards, opt);
    EXPECT_EQ(input_key(sc.rig, sc.stack, sc.cards, opt), base);
    const TestScene again = make_swaying_plant({});
    EXPECT_EQ(input_key(again.rig, again.stack, again.cards, opt), base);

    std::set<std::uint64_t> seen{base};
    auto differs = [&](const RigData& rig, const LayerStack& stack, const CardSet& cards, const RenderOptions& o,
                       const char* what) {
        const std::uint64_t k = input_key(rig, stack, cards, o);
        EXPECT_TRUE(seen.insert(k).second) << what << " did not change the key";
    };
    {
        LayerStack s = sc.stack;  // one float of one pixel, by one ulp
        float& v = s.layers[1].image.pixels[1234];
        v = std::nextafter(v, 2.0f);
        differs(sc.rig, s, sc.cards, opt, "a pixel");
    }
    {
        LayerStack s = sc.stack;
        s.layers[1].opacity = 0.5f;
        differs(sc.rig, s, sc.cards, opt, "a layer's opacity");
    }
    {
        LayerStack s = sc.stack;
        s.layers[1].blend = BlendMode::Screen;
        differs(sc.rig, s, sc.cards, opt, "a layer's blend mode");
    }
    {
        LayerStack s = sc.stack;
        s.layers[1].x += 1;
        differs(sc.rig, s, sc.cards, opt, "a layer's position");
    }
    {
        CardSet c = sc.cards;
        c.meshes[0].vertices[3].rest.x += 1e-9;
        differs(sc.rig, sc.stack, c, opt, "a card vertex");
    }
    {
        CardSet c = sc.cards;
        c.meshes[0].vertices[3].weights[0] = 0.5f;
        differs(sc.rig, sc.stack, c, opt, "a skinning weight");
    }
    {
        RigData r = sc.rig;
        r.nodes[2].pos.y -= 1;
        differs(r, sc.stack, sc.cards, opt, "a rest node");
    }
    {
        // The shutter's offset and sample count are the blur's: another makes another blurred
        // render, and none changes a sharp one's key.
        RenderOptions blur = opt, offset = opt, samples = opt;
        blur.shutter_angle_deg = offset.shutter_angle_deg = samples.shutter_angle_deg = 180;
        offset.shutter_offset = 1;
        samples.blur_samples = 16;
        const std::uint64_t b = input_key(sc.rig, sc.stack, sc.cards, blur);
        EXPECT_NE(input_key(sc.rig, sc.stack, sc.cards, offset), b);
        EXPECT_NE(input_key(sc.rig, sc.stack, sc.cards, samples), b);
        RenderOptions sharp_offset = opt;
        sharp_offset.shutter_offset = 1;
        EXPECT_EQ(input_key(sc.rig, sc.stack, sc.cards, sharp_offset), input_key(sc.rig, sc.stack, sc.cards, opt));
    }
    for (int i = 0; i < 3; ++i) {
        RenderOptions o = opt;
        if (i == 0) o.shutter_angle_deg = 180;
        if (i == 1) o.scale = 0.5;
        if (i == 2) o.fps = 25;
        differs(sc.rig, sc.stack, sc.cards, o, "an option");
    }

    const std::uint64_t m = motion_key(sc.motion);
    Motion named = sc.motion;
    named.fps = 30;  // evaluates the same at every t
    EXPECT_EQ(motion_key(named), m);
    Motion other = sc.motion;
    other.channels[0].harmonics[0] *= 1.0 + 1e-12;
    EXPECT_NE(motion_key(other), m);
    other = sc.motion;
    other.period *= 2;
    EXPECT_NE(motion_key(other), m);
    // A coefficient, mean or sample of -0 moves nothing differently from +0 (a bake leaves some
    // at -0, which the packed motion file reads back as +0): the same key as with +0.
    Motion zero = sc.motion;
    zero.channels[0].harmonics[0] = {0.0, 0.0};
    zero.channels[0].mean = 0.0;
    Motion negative = zero;
    negative.channels[0].harmonics[0] = {-0.0, -0.0};
    negative.channels[0].mean = -0.0;
    ASSERT_TRUE(std::signbit(negative.channels[0].mean));
    EXPECT_EQ(motion_key(negative), motion_key(zero));
    EXPECT_NE(motion_key(zero), m);
    Motion walk;  // a sampled channel
    walk.periodic = false;
    walk.channels.push_back(Channel{});
    walk.channels[0].t0 = 0.0;
    walk.channels[0].dt = 0.5;
    walk.channels[0].samples = {0.0, 1.0, 0.0};
    Motion walk_negative = walk;
    walk_negative.channels[0].samples = {-0.0, 1.0, -0.0};
    walk_negative.channels[0].t0 = -0.0;
    EXPECT_EQ(motion_key(walk_negative), motion_key(walk));
}

TEST(RenderKey, PlateKeyFollowsThePlateOptionsButNotTheFrame) {
    const PlateOptions po;
    const std::string base = plate_render_key(1, 2, 1001, 240, "cfg", po);
    EXPECT_EQ(base.size(), 16u);
    PlateOptions frame = po;
    frame.frame = 1077;
    EXPECT_EQ(plate_render_key(1, 2, 1001, 240, "cfg", frame), base);
    std::set<std::string> seen{base};
    auto differs = [&](const std::string& k, const char* what) { EXPECT_TRUE(seen.insert(k).second) << what; };
    differs(plate_render_key(9, 2, 1001, 240, "cfg", po), "the inputs");
    differs(plate_render_key(1, 9, 1001, 240, "cfg", po), "the motion");
    differs(plate_render_key(1, 2, 1, 240, "cfg", po), "the start frame");
    differs(plate_render_key(1, 2, 1001, 0, "cfg", po), "wrapping");
    differs(plate_render_key(1, 2, 1001, 240, "cfg2", po), "the colour config");
    PlateOptions o = po;
    o.half = false;
    differs(plate_render_key(1, 2, 1001, 240, "cfg", o), "float");
    o = po;
    o.compression = PlateCompression::Dwaa;
    differs(plate_render_key(1, 2, 1001, 240, "cfg", o), "compression");
    // The DWA level changes a DWA plate's bytes, and no other codec's.
    o.dwa_level = 200;
    differs(plate_render_key(1, 2, 1001, 240, "cfg", o), "the DWA level");
    o = po;
    o.dwa_level = 200;
    EXPECT_EQ(plate_render_key(1, 2, 1001, 240, "cfg", o), base) << "zip does not read the DWA level";
    o = po;
    o.colour_space = "Linear Rec.709 (sRGB)";
    differs(plate_render_key(1, 2, 1001, 240, "cfg", o), "output space");
    o = po;
    o.software = "dyntex 9.9";
    differs(plate_render_key(1, 2, 1001, 240, "cfg", o), "version");
}
