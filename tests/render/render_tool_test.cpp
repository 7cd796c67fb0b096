// `dyntex render` end to end on the bundled examples: rest identity, seamless loop, motion
// vectors on bamboo, and an interrupted render resumed with --skip-existing.
#include <gtest/gtest.h>

#include <optional>

#include <OpenImageIO/imageio.h>
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <complex>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <thread>

#include "dyntex/core/composite.hpp"
#include "dyntex/formats/colour.hpp"
#include "dyntex/formats/layer_stack_io.hpp"
#include "dyntex/formats/motion_json.hpp"
#include "dyntex/formats/cryptomatte.hpp"
#include "dyntex/formats/plate_writer.hpp"
#include "dyntex/formats/shot_json.hpp"
#include "dyntex/render/test_scene.hpp"

extern char** environ;

using namespace dyntex;
namespace fs = std::filesystem;

namespace {

const std::string kExamples = std::string(DYNTEX_SOURCE_DIR) + "/pipeline_examples";

fs::path temp_dir(const std::string& name) {
    const fs::path d = fs::temp_directory_path() / ("dyntex_render_" + name + "_" + std::to_string(::getpid()));
    fs::remove_all(d);
    fs::create_directories(d);
    return d;
}

// A reference tool's listing (stdout and stderr) and its exit status in `status`.
std::string tool_output(const std::string& cmd, int& status) {
    std::string out;
    FILE* f = ::popen((cmd + " 2>&1").c_str(), "r");
    if (!f) { status = -1; return out; }
    char buf[4096];
    for (std::size_t k; (k = std::fread(buf, 1, sizeof buf, f)) > 0;) out.append(buf, k);
    status = ::pclose(f);
    return out;
}

// What `dyntex render SHOT --motion MOTION <args>` says (stdout and stderr), and its status.
std::string render_output(const std::string& shot, const std::string& motion, const std::string& args, int& status) {
    return tool_output(std::string(DYNTEX_TOOL) + " render " + shot + " --motion " + motion + " " + args, status);
}

int run_tool(const std::string& args) {
    const std::string cmd = std::string(DYNTEX_TOOL) + " -q " + args + " 2>&1";
    const int rc = std::system(cmd.c_str());
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

// Part 0 of a plate (the composite) with its motion channels, as floats.
struct Plate {
    ImageRGBA rgba;
    std::vector<float> fwd, bwd;  // (dx, dy) image axes, y down (converted from forward.v up)
};
Plate read_plate(const std::string& path) {
    Plate p;
    auto in = OIIO::ImageInput::open(path);
    EXPECT_TRUE(in) << path;
    if (!in) return p;
    const OIIO::ImageSpec& s = in->spec();
    p.rgba.width = s.width;
    p.rgba.height = s.height;
    p.rgba.pixels.resize(static_cast<std::size_t>(s.width) * s.height * 4);
    EXPECT_TRUE(in->read_image(0, 0, 0, 4, OIIO::TypeDesc::FLOAT, p.rgba.pixels.data()));
    const int fu = s.channelindex("forward.u");
    if (fu >= 0) {
        std::vector<float> all(static_cast<std::size_t>(s.width) * s.height * s.nchannels);
        EXPECT_TRUE(in->read_image(0, 0, 0, s.nchannels, OIIO::TypeDesc::FLOAT, all.data()));
        const int fv = s.channelindex("forward.v"), bu = s.channelindex("backward.u"), bv = s.channelindex("backward.v");
        const std::size_t n = static_cast<std::size_t>(s.width) * s.height;
        p.fwd.resize(n * 2);
        p.bwd.resize(n * 2);
        for (std::size_t i = 0; i < n; ++i) {
            const float* px = &all[i * s.nchannels];
            p.fwd[i * 2] = px[fu];
            p.fwd[i * 2 + 1] = -px[fv];  // the plate's v points up
            p.bwd[i * 2] = px[bu];
            p.bwd[i * 2 + 1] = -px[bv];
        }
    }
    return p;
}

// The bamboo example's layers, bottom to top (its generator puts crossing branches and
// overlapping leaves on separate layers; tests/tool/examples_test.cpp pins the list).
const char* const kBambooLayers[] = {"background", "culm",   "branch_1", "branch_2", "leaf_1",
                                     "leaf_2",     "leaf_3", "leaf_4",   "leaf_5",   "leaf_6"};

// A small deterministic sway of every bone of a shot's rig (harmonics 3 and 4 of the loop),
// written as a motion file.
std::string write_sway_motion(const ShotData& shot, const fs::path& dir, double amplitude) {
    Motion m;
    m.source = "plant";
    m.period = shot.period;
    m.fps = shot.fps;
    for (std::size_t b = 0; b < shot.rig.bones.size(); ++b) {
        Channel c;
        c.kind = ChannelKind::BoneAngle;
        c.index = static_cast<int>(b);
        c.harmonics = {std::polar(0.0, 0.0), std::polar(0.0, 0.0), std::polar(amplitude, 0.7 * b), std::polar(0.3 * amplitude, 1.3 * b)};
        m.channels.push_back(c);
    }
    const std::string path = (dir / (shot.name + ".motion.json")).string();
    EXPECT_TRUE(write_motion(path, m, shot.rig, nlohmann::json::object()));
    return path;
}

// The bundled grass with a small sway written into a fresh temporary folder: what most render
// CLI tests start from. `shot` is empty (and the test has failed) when the shot does not load.
struct GrassSway {
    fs::path dir;
    std::string shot_path = kExamples + "/grass/grass.shot.json";
    std::optional<ShotData> shot;
    std::string motion;
};
GrassSway grass_sway(const std::string& name) {
    GrassSway g;
    g.dir = temp_dir(name);
    Result<ShotData> shot = load_shot(g.shot_path);
    if (!shot) {
        ADD_FAILURE() << shot.error().to_string();
        return g;
    }
    g.shot = shot.value();
    g.motion = write_sway_motion(*g.shot, g.dir, 0.03);
    return g;
}

// A copy of bundled example `name`'s shot in dir (its layers and rig still the example's), changed
// by edit; returns its path.
std::string example_shot_variant(const std::string& name, const fs::path& dir, const std::function<void(nlohmann::json&)>& edit) {
    const std::string src = kExamples + "/" + name + "/" + name + ".shot.json";
    nlohmann::json doc = nlohmann::json::parse(std::ifstream(src));
    doc["layers"]["psd"] = kExamples + "/" + name + "/" + doc["layers"]["psd"].get<std::string>();
    doc["rig"] = kExamples + "/" + name + "/" + doc["rig"].get<std::string>();
    edit(doc);
    const std::string path = (dir / (name + ".shot.json")).string();
    std::ofstream(path) << doc.dump(2);
    return path;
}

// A shot as the tool loads it: the shot file, its colour config and its layer stack.
struct LoadedShot {
    ShotData shot;
    ColourConfig cc;
    LayerStack stack;
};

// The shot at `path` and its layers (`linear_blend`: read as if the shot asked for the default
// linear blend); nothing, after a test failure naming what failed to load.
std::optional<LoadedShot> load_shot_and_layers(const std::string& path, bool linear_blend = false) {
    Result<ShotData> shot = load_shot(path);
    if (!shot) {
        ADD_FAILURE() << shot.error().to_string();
        return std::nullopt;
    }
    Result<ColourConfig> cc = ColourConfig::load(shot->ocio_config);
    if (!cc) {
        ADD_FAILURE() << cc.error().to_string();
        return std::nullopt;
    }
    ShotData for_layers = shot.value();
    if (linear_blend) for_layers.blend_painting = false;
    Result<LayerStack> stack = load_layer_stack(for_layers, cc.value());
    if (!stack) {
        ADD_FAILURE() << stack.error().to_string();
        return std::nullopt;
    }
    return LoadedShot{std::move(shot.value()), std::move(cc.value()), std::move(stack.value())};
}

// The stack's layers composited in their sRGB-encoded values (as Photoshop blends), sRGB - Texture.
ImageRGBA encoded_value_composite(const LayerStack& stack, const ColourConfig& cc) {
    LayerStack encoded = stack;
    for (Layer& l : encoded.layers) EXPECT_TRUE(cc.convert(l.image, stack.working_space, "sRGB - Texture")) << l.name;
    return composite_layers(encoded);
}

// Channel c of an RGBA canvas (w px a row) at pixel-index coordinates (px, py), bilinear,
// clamped to the picture: frame f's prediction of frame f+1 along a vector.
double bilinear_rgba(const std::vector<float>& rgba, int w, int h, double px, double py, int c) {
    const int x0 = std::clamp(static_cast<int>(std::floor(px)), 0, w - 2), y0 = std::clamp(static_cast<int>(std::floor(py)), 0, h - 2);
    const double ax = std::clamp(px - x0, 0.0, 1.0), ay = std::clamp(py - y0, 0.0, 1.0);
    auto at = [&](int xx, int yy) { return double(rgba[(static_cast<std::size_t>(yy) * w + xx) * 4 + c]); };
    return (1 - ay) * ((1 - ax) * at(x0, y0) + ax * at(x0 + 1, y0)) + ay * ((1 - ax) * at(x0, y0 + 1) + ax * at(x0 + 1, y0 + 1));
}

}  // namespace

TEST(RenderTool, RestReproducesEveryExampleComposite) {
    const fs::path dir = temp_dir("rest");
    for (const char* name : {"grass", "bamboo", "person"}) {
        const std::string shot_path = kExamples + "/" + name + "/" + name + ".shot.json";
        const std::string out = (dir / (std::string(name) + ".####.exr")).string();
        ASSERT_EQ(run_tool("render " + shot_path + " --rest --frames 1001 --float --single-part -o " + out), 0) << name;
        const std::optional<LoadedShot> s = load_shot_and_layers(shot_path);
        ASSERT_TRUE(s);
        const ShotData& shot = s->shot;
        // The input composite: its layers "over" in linear light, converted to the output space.
        ImageRGBA ref = composite_layers(s->stack);
        ASSERT_TRUE(s->cc.convert(ref, s->stack.working_space, shot.output_space));
        const Plate plate = read_plate(expand_frame_pattern(out, 1001));
        ASSERT_EQ(plate.rgba.pixels.size(), ref.pixels.size());
        std::vector<unsigned char> a, b;
        ASSERT_TRUE(s->cc.to_display_rgba8(plate.rgba, shot.output_space, shot.display, shot.view, a));
        ASSERT_TRUE(s->cc.to_display_rgba8(ref, shot.output_space, shot.display, shot.view, b));
        int worst = 0;
        for (std::size_t i = 0; i < a.size(); ++i) worst = std::max(worst, std::abs(int(a[i]) - int(b[i])));
        EXPECT_LE(worst, 1) << name << ": display code values differ by " << worst;
    }
    fs::remove_all(dir);
}

TEST(RenderTool, NonLinearOutputSpaceEncodesTheLinearComposite) {
    // Plates in a display-referred space ("sRGB - Texture", as some cel pipelines deliver) are the
    // same scene-linear composite, only encoded: the layers must not be blended in the encoded
    // space (where a soft edge over a light background comes out darker). The person example's
    // anti-aliased outlines over its pale sky tell the two apart.
    const fs::path dir = temp_dir("srgb_out");
    const std::string shot_path =
        example_shot_variant("person", dir, [](nlohmann::json& doc) { doc["colour"]["output_space"] = "sRGB - Texture"; });
    const std::string out = (dir / "person.####.exr").string();
    ASSERT_EQ(run_tool("render " + shot_path + " --rest --frames 1001 --float -o " + out), 0);
    const std::optional<LoadedShot> s = load_shot_and_layers(shot_path);
    ASSERT_TRUE(s);
    const LayerStack& stack = s->stack;
    const ColourConfig& cc = s->cc;
    ImageRGBA ref = composite_layers(stack);
    ASSERT_TRUE(cc.convert(ref, stack.working_space, "sRGB - Texture"));
    // The same layers blended in the encoded space (what must NOT come out).
    const ImageRGBA wrong = encoded_value_composite(stack, cc);
    const Plate plate = read_plate(expand_frame_pattern(out, 1001));
    ASSERT_EQ(plate.rgba.pixels.size(), ref.pixels.size());
    double worst = 0, apart = 0;
    for (std::size_t i = 0; i < ref.pixels.size(); ++i) {
        worst = std::max(worst, std::abs(double(plate.rgba.pixels[i]) - ref.pixels[i]));
        apart = std::max(apart, std::abs(double(wrong.pixels[i]) - ref.pixels[i]));
    }
    EXPECT_GT(apart, 4.0 / 255) << "the example should tell linear from encoded blending apart";
    EXPECT_LE(worst, 1.0 / 255 + 1e-6) << "the plate is not the linear composite, encoded";
    // Each layer part is that layer alone, encoded (over its data window).
    auto in = OIIO::ImageInput::open(expand_frame_pattern(out, 1001));
    ASSERT_TRUE(in);
    EXPECT_EQ(in->spec().get_string_attribute("oiio:ColorSpace"), "sRGB - Texture");
    int parts = 0;
    for (int sub = 1; in->seek_subimage(sub, 0); ++sub, ++parts) {
        const OIIO::ImageSpec& ps = in->spec();
        const std::string name = ps.get_string_attribute("oiio:subimagename");
        LayerStack one = stack;
        one.layers.clear();
        for (const Layer& l : stack.layers)
            if (l.name == name) one.layers.push_back(l);
        ASSERT_EQ(one.layers.size(), 1u) << name;
        ImageRGBA lref = composite_layers(one);
        ASSERT_TRUE(cc.convert(lref, stack.working_space, "sRGB - Texture"));
        std::vector<float> px(ps.image_pixels() * 4);
        ASSERT_TRUE(in->read_image(sub, 0, 0, 4, OIIO::TypeDesc::FLOAT, px.data()));
        double lw = 0;
        for (int y = 0; y < ps.height; ++y)
            for (int x = 0; x < ps.width; ++x)
                for (int c = 0; c < 4; ++c) {
                    const std::size_t r = (static_cast<std::size_t>(y + ps.y) * lref.width + (x + ps.x)) * 4 + c;
                    lw = std::max(lw, std::abs(double(px[(static_cast<std::size_t>(y) * ps.width + x) * 4 + c]) - lref.pixels[r]));
                }
        // (Pixels of alpha 1/255 and less hold no card: the rest identity's 1/255.)
        EXPECT_LE(lw, 1.0 / 255 + 1e-6) << "layer part " << name;
    }
    EXPECT_GT(parts, 1);
    fs::remove_all(dir);
}

TEST(RenderTool, PaintingBlendMatchesThePaintingProgramsComposite) {
    // colour.blend "painting": the layers are composited in the space their art is encoded in, as
    // Photoshop blends, so the rest plate is the encoded-value composite (the one the linear
    // default must not give; see NonLinearOutputSpaceEncodesTheLinearComposite), in ACEScg.
    const fs::path dir = temp_dir("painting_blend");
    const std::string shot_path =
        example_shot_variant("person", dir, [](nlohmann::json& doc) { doc["colour"]["blend"] = "painting"; });
    const std::string out = (dir / "person.####.exr").string();
    ASSERT_EQ(run_tool("render " + shot_path + " --rest --frames 1001 --float --single-part -o " + out), 0);
    // The layers as the linear default reads them, to blend them both ways here.
    const std::optional<LoadedShot> s = load_shot_and_layers(shot_path, /*linear_blend=*/true);
    ASSERT_TRUE(s);
    EXPECT_TRUE(s->shot.blend_painting);
    const ShotData& shot = s->shot;
    const ColourConfig& cc = s->cc;
    ImageRGBA ref = encoded_value_composite(s->stack, cc);  // blended in the encoded values
    ASSERT_TRUE(cc.convert(ref, "sRGB - Texture", "ACEScg"));
    ImageRGBA lin = composite_layers(s->stack);
    const Plate plate = read_plate(expand_frame_pattern(out, 1001));
    ASSERT_EQ(plate.rgba.pixels.size(), ref.pixels.size());
    std::vector<unsigned char> a, b, c;
    ASSERT_TRUE(cc.to_display_rgba8(plate.rgba, "ACEScg", shot.display, shot.view, a));
    ASSERT_TRUE(cc.to_display_rgba8(ref, "ACEScg", shot.display, shot.view, b));
    ASSERT_TRUE(cc.to_display_rgba8(lin, "ACEScg", shot.display, shot.view, c));
    int worst = 0, apart = 0;
    for (std::size_t i = 0; i < a.size(); ++i) {
        worst = std::max(worst, std::abs(int(a[i]) - int(b[i])));
        apart = std::max(apart, std::abs(int(a[i]) - int(c[i])));
    }
    EXPECT_LE(worst, 1) << "display code values differ from the encoded-value composite by " << worst;
    EXPECT_GT(apart, 4) << "the painting blend should differ visibly from the linear one at soft edges";
    fs::remove_all(dir);
}

TEST(RenderTool, LoopIsSeamlessAndVectorsPredictBamboo) {
    const fs::path dir = temp_dir("loop");
    const std::string shot_path = kExamples + "/bamboo/bamboo.shot.json";
    Result<ShotData> shot = load_shot(shot_path);
    ASSERT_TRUE(shot) << shot.error().to_string();
    const std::string motion = write_sway_motion(shot.value(), dir, 0.1);
    const long n = std::lround(shot->period * shot->fps);
    const int first = shot->start_frame;
    const std::string out = (dir / "bamboo.####.exr").string();
    ASSERT_EQ(run_tool("-j 2 render " + shot_path + " --motion " + motion + " --single-part --float --frames " +
                       std::to_string(first) + "," + std::to_string(first + 50) + "," + std::to_string(first + 51) +
                       "," + std::to_string(first + n) + " -o " + out),
              0);
    const Plate a = read_plate(expand_frame_pattern(out, first));
    const Plate b = read_plate(expand_frame_pattern(out, first + static_cast<int>(n)));
    ASSERT_EQ(a.rgba.pixels, b.rgba.pixels) << "frame first+N must equal frame first";
    ASSERT_EQ(a.fwd, b.fwd);

    // Warp frame f onto f+1 (see renderer_test.cpp: forward/backward consistent pixels).
    const Plate f0 = read_plate(expand_frame_pattern(out, first + 50));
    const Plate f1 = read_plate(expand_frame_pattern(out, first + 51));
    const int W = f0.rgba.width, H = f0.rgba.height;
    double still = 0, warped = 0;
    long used = 0, occluded = 0, moving = 0;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const std::size_t i = static_cast<std::size_t>(y) * W + x;
            const double bx = f1.bwd[i * 2], by = f1.bwd[i * 2 + 1];
            const double px = x + bx, py = y + by;  // pixel-index coordinates
            const int ix = std::clamp(static_cast<int>(std::lround(px)), 0, W - 1);
            const int iy = std::clamp(static_cast<int>(std::lround(py)), 0, H - 1);
            const std::size_t j = static_cast<std::size_t>(iy) * W + ix;
            if (std::hypot(f0.fwd[j * 2] + bx, f0.fwd[j * 2 + 1] + by) > 0.5) { ++occluded; continue; }
            for (int c = 0; c < 4; ++c) {
                const double pred = bilinear_rgba(f0.rgba.pixels, W, H, px, py, c);
                const double truth = f1.rgba.pixels[i * 4 + c];
                still += std::pow(f0.rgba.pixels[i * 4 + c] - truth, 2);
                warped += std::pow(pred - truth, 2);
            }
            if (std::hypot(bx, by) > 0.5) ++moving;
            ++used;
        }
    EXPECT_GT(moving, 20000);
    EXPECT_LT(occluded, 0.25 * moving);
    still = std::sqrt(still / used);
    warped = std::sqrt(warped / used);
    // The issue's figure: at least twice as well (RMS) as the frame itself. The composite's
    // vectors are those of the moving layers (see renderer.hpp), so the leaves' anti-aliased
    // edges move with them; measured 0.25 (0.29 when all leaves were one layer and tore).
    EXPECT_LT(warped, 0.5 * still) << "still " << still << " warped " << warped << " moving " << moving
                                   << " occluded " << occluded;
    fs::remove_all(dir);
}

// One layer part of a plate over the whole canvas (zero outside its data window), with its own
// vectors converted to image axes.
struct LayerPart {
    int width = 0, height = 0;
    std::vector<float> rgba, fwd, bwd;
};
LayerPart read_layer_part(const std::string& path, const std::string& part) {
    LayerPart p;
    auto in = OIIO::ImageInput::open(path);
    EXPECT_TRUE(in) << path;
    if (!in) return p;
    for (int sub = 0; in->seek_subimage(sub, 0); ++sub) {
        const OIIO::ImageSpec& s = in->spec();
        if (s.get_string_attribute("oiio:subimagename") != part) continue;
        p.width = s.full_width;
        p.height = s.full_height;
        const auto n = static_cast<std::size_t>(p.width) * p.height;
        p.rgba.assign(n * 4, 0.0f);
        p.fwd.assign(n * 2, 0.0f);
        p.bwd.assign(n * 2, 0.0f);
        std::vector<float> all(static_cast<std::size_t>(s.width) * s.height * s.nchannels);
        EXPECT_TRUE(in->read_image(sub, 0, 0, s.nchannels, OIIO::TypeDesc::FLOAT, all.data()));
        const int rgba[4] = {s.channelindex(part + ".R"), s.channelindex(part + ".G"), s.channelindex(part + ".B"),
                             s.channelindex(part + ".A")};
        const int fu = s.channelindex(part + ".forward.u"), fv = s.channelindex(part + ".forward.v");
        const int bu = s.channelindex(part + ".backward.u"), bv = s.channelindex(part + ".backward.v");
        EXPECT_TRUE(rgba[0] >= 0 && rgba[3] >= 0 && fu >= 0 && fv >= 0 && bu >= 0 && bv >= 0) << path << " " << part;
        if (rgba[0] < 0 || rgba[3] < 0 || fu < 0 || fv < 0 || bu < 0 || bv < 0) return p;
        for (int y = 0; y < s.height; ++y)
            for (int x = 0; x < s.width; ++x) {
                const float* px = &all[(static_cast<std::size_t>(y) * s.width + x) * s.nchannels];
                const std::size_t o = static_cast<std::size_t>(y + s.y) * p.width + (x + s.x);
                for (int c = 0; c < 4; ++c) p.rgba[o * 4 + c] = px[rgba[c]];
                p.fwd[o * 2] = px[fu];
                p.fwd[o * 2 + 1] = -px[fv];  // the plate's v points up
                p.bwd[o * 2] = px[bu];
                p.bwd[o * 2 + 1] = -px[bv];
            }
        return p;
    }
    ADD_FAILURE() << path << " has no part " << part;
    return p;
}

TEST(RenderTool, LayerPartsCarryTheirOwnVectors) {
    // --layer-vectors: each layer part has its own forward/backward channels, listed by the
    // reference tools, and warping a moving layer part along them predicts that part in the next
    // frame at least twice as well (RMS) as the part itself does.
    const fs::path dir = temp_dir("layer_vectors");
    const std::string shot_path = kExamples + "/bamboo/bamboo.shot.json";
    Result<ShotData> shot = load_shot(shot_path);
    ASSERT_TRUE(shot) << shot.error().to_string();
    const std::string motion = write_sway_motion(shot.value(), dir, 0.1);
    const int first = shot->start_frame;
    const std::string out = (dir / "bamboo.####.exr").string();
    ASSERT_EQ(run_tool("-j 2 render " + shot_path + " --motion " + motion + " --layer-vectors --float --frames " +
                       std::to_string(first + 50) + "-" + std::to_string(first + 51) + " -o " + out),
              0);
    const std::string p0 = expand_frame_pattern(out, first + 50), p1 = expand_frame_pattern(out, first + 51);
    // The reference tools list every layer part's vector channels.
    for (const std::string& tool : {"exrheader " + p0, "oiiotool -a --info -v " + p0}) {
        int status = -1;
        const std::string listing = tool_output(tool, status);
        EXPECT_EQ(status, 0) << tool << "\n" << listing;
        for (const char* part : kBambooLayers)
            for (const char* c : {"forward.u", "forward.v", "backward.u", "backward.v"})
                EXPECT_NE(listing.find(std::string(part) + "." + c), std::string::npos) << tool << ": " << part << "." << c;
    }
    // --skip-existing accepts these plates only with the same choice.
    PlateExpectation ex;
    ex.width = 1920;
    ex.height = 1080;
    ex.part_names = {"composite"};
    ex.part_names.insert(ex.part_names.end(), std::begin(kBambooLayers), std::end(kBambooLayers));
    ex.layer_vectors = true;
    EXPECT_TRUE(check_plate(p0, ex));

    // The still background's vectors are zero; the moving layers' predict them.
    const LayerPart bg = read_layer_part(p0, "background");
    EXPECT_TRUE(std::all_of(bg.fwd.begin(), bg.fwd.end(), [](float v) { return v == 0.0f; }));
    // (The last leaf layers hold a few leaves each: the three largest tell.)
    for (const char* name : {"culm", "branch_1", "leaf_1", "leaf_2", "leaf_3"}) {
        const LayerPart f0 = read_layer_part(p0, name), f1 = read_layer_part(p1, name);
        ASSERT_EQ(f0.width, 1920);
        ASSERT_EQ(f1.width, 1920);
        const int W = f0.width, H = f0.height;
        double still = 0, warped = 0;
        long used = 0, moving = 0;
        for (int y = 0; y < H; ++y)
            for (int x = 0; x < W; ++x) {
                const std::size_t i = static_cast<std::size_t>(y) * W + x;
                if (f0.rgba[i * 4 + 3] == 0.0f && f1.rgba[i * 4 + 3] == 0.0f) continue;  // neither frame has the layer here
                // Backward vectors of f+1 point to where the surface was in f (as in the composite's test).
                const double bx = f1.bwd[i * 2], by = f1.bwd[i * 2 + 1];
                const double px = x + bx, py = y + by;
                for (int c = 0; c < 4; ++c) {
                    const double pred = bilinear_rgba(f0.rgba, W, H, px, py, c);
                    const double truth = f1.rgba[i * 4 + c];
                    still += std::pow(f0.rgba[i * 4 + c] - truth, 2);
                    warped += std::pow(pred - truth, 2);
                }
                if (std::hypot(bx, by) > 0.5) ++moving;
                ++used;
            }
        EXPECT_GT(moving, 1000) << name;
        still = std::sqrt(still / used);
        warped = std::sqrt(warped / used);
        // Measured: culm 0.24, branch 0.27, leaf_1..3 0.23, 0.24, 0.26 of the part's own RMS (0.34 when all
        // leaves were one layer and tore where they crossed).
        EXPECT_LT(warped, 0.5 * still) << name << ": still " << still << " warped " << warped << " moving " << moving;
    }
    // Without the flag the plates keep their layout (layer parts without vectors), and a plate
    // without them does not pass for one with them.
    const std::string plain = (dir / "plain.####.exr").string();
    ASSERT_EQ(run_tool("render " + shot_path + " --motion " + motion + " --frames " + std::to_string(first) + " -o " + plain), 0);
    const std::string q = expand_frame_pattern(plain, first);
    EXPECT_FALSE(check_plate(q, ex));
    ex.layer_vectors = false;
    EXPECT_TRUE(check_plate(q, ex));
    EXPECT_EQ(run_tool("render " + shot_path + " --motion " + motion + " --layer-vectors --single-part -o " + plain), 2);
    // Nor does one with more than asked for, or with another colour type: a resumed render
    // must not mix layouts in one sequence.
    const Status extra = check_plate(p0, ex);
    ASSERT_FALSE(extra);
    EXPECT_NE(extra.error().to_string().find("which this render does not write"), std::string::npos) << extra.error().to_string();
    ex.layer_vectors = true;
    ex.half = true;
    EXPECT_FALSE(check_plate(p0, ex));  // written with --float
    ex.half = false;
    EXPECT_TRUE(check_plate(p0, ex));
    // --skip-existing re-renders the plate that lacks the layer vectors now asked for.
    ASSERT_EQ(run_tool("render " + shot_path + " --motion " + motion + " --layer-vectors --skip-existing --frames " +
                       std::to_string(first) + " -o " + plain),
              0);
    ex.half = true;
    EXPECT_TRUE(check_plate(q, ex));
    fs::remove_all(dir);
}

TEST(RenderTool, ShotAsksForLayerVectors) {
    // outputs.layer_vectors in the shot file does what --layer-vectors does.
    const fs::path dir = temp_dir("shot_layer_vectors");
    const std::string shot_path =
        example_shot_variant("grass", dir, [](nlohmann::json& doc) { doc["outputs"]["layer_vectors"] = true; });
    const std::optional<LoadedShot> loaded = load_shot_and_layers(shot_path);
    ASSERT_TRUE(loaded);
    EXPECT_TRUE(loaded->shot.outputs.layer_vectors);
    const std::string motion = write_sway_motion(loaded->shot, dir, 0.1);
    const std::string out = (dir / "grass.####.exr").string();
    ASSERT_EQ(run_tool("render " + shot_path + " --motion " + motion + " --frames 1001 -o " + out), 0);
    const LayerStack* stack = &loaded->stack;
    std::vector<std::string> layers;
    for (const Layer& l : stack->layers)
        if (l.visible && l.image.width > 0 && l.image.height > 0) layers.push_back(l.name);
    PlateExpectation ex;
    ex.width = stack->canvas_width;
    ex.height = stack->canvas_height;
    ex.part_names = plate_part_names(layers, false);
    ex.layer_vectors = true;
    const Status s = check_plate(expand_frame_pattern(out, 1001), ex);
    EXPECT_TRUE(s) << s.error().to_string();
    fs::remove_all(dir);
}

TEST(RenderTool, KilledRenderLeavesNoPartialPlateAndResumes) {
    const fs::path dir = temp_dir("kill");
    const std::string shot_path = kExamples + "/grass/grass.shot.json";
    Result<ShotData> shot = load_shot(shot_path);
    ASSERT_TRUE(shot) << shot.error().to_string();
    const std::string motion = write_sway_motion(shot.value(), dir, 0.03);
    const std::string out = (dir / "plates" / "grass.%04d.exr").string();
    const int first = shot->start_frame, count = 24;
    const std::string frames = std::to_string(first) + "-" + std::to_string(first + count - 1);

    std::vector<std::string> args = {DYNTEX_TOOL, "-q", "-j", "1", "render", shot_path, "--motion", motion,
                                     "--frames", frames, "-o", out};
    std::vector<char*> argv;
    for (auto& s : args) argv.push_back(s.data());
    argv.push_back(nullptr);
    pid_t pid = 0;
    ASSERT_EQ(posix_spawn(&pid, DYNTEX_TOOL, nullptr, nullptr, argv.data(), environ), 0);
    // Kill it once a few plates are there, while it is writing the next ones.
    auto plates = [&] {
        int k = 0;
        if (fs::exists(dir / "plates"))
            for (const auto& e : fs::directory_iterator(dir / "plates"))
                if (e.path().filename().string().rfind("grass.", 0) == 0) ++k;
        return k;
    };
    const auto t0 = std::chrono::steady_clock::now();
    while (plates() < 3 && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(120))
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    std::this_thread::sleep_for(std::chrono::milliseconds(150));
    ::kill(pid, SIGKILL);
    int status = 0;
    ::waitpid(pid, &status, 0);
    const int before = plates();
    ASSERT_GE(before, 3);
    ASSERT_LT(before, count) << "the render finished before it could be killed";

    PlateExpectation ex;
    ex.width = 1280;
    ex.height = 720;
    ex.part_names = plate_part_names({"background", "grass_back", "grass_front"}, false);
    std::map<std::string, fs::file_time_type> kept;
    for (const auto& e : fs::directory_iterator(dir / "plates")) {
        const std::string fname = e.path().filename().string();
        if (fname.rfind("grass.", 0) != 0) continue;  // temporaries are ".grass...."
        EXPECT_TRUE(check_plate(e.path().string(), ex)) << fname << " is a partial plate under a final name";
        kept[e.path().string()] = fs::last_write_time(e.path());
    }

    ASSERT_EQ(run_tool("render " + shot_path + " --motion " + motion + " --frames " + frames + " -o " + out +
                       " --skip-existing"),
              0);
    EXPECT_EQ(plates(), count);
    // The killed render's hidden temporaries are gone too.
    for (const auto& e : fs::directory_iterator(dir / "plates"))
        EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos) << e.path() << " left behind";
    for (int f = first; f < first + count; ++f) {
        const std::string p = expand_frame_pattern(out, f);
        EXPECT_TRUE(check_plate(p, ex)) << p;
        if (kept.count(p)) {
            EXPECT_EQ(fs::last_write_time(p), kept[p]) << p << " was rendered again";
        }
    }
    fs::remove_all(dir);
}

// --overscan (or the shot's outputs.overscan): plates whose data windows reach past the canvas,
// as exrheader reads them; the preview is the canvas; a plate of another overscan is rendered
// again under --skip-existing.
TEST(RenderTool, OverscanPlatesReachPastTheCanvas) {
    const GrassSway g = grass_sway("overscan");
    ASSERT_TRUE(g.shot);
    const fs::path& dir = g.dir;
    const std::string &shot_path = g.shot_path, &motion = g.motion;
    const std::string out = (dir / "g.####.exr").string(), plate = (dir / "g.1001.exr").string();
    int status = 0;
    std::string said = render_output(shot_path, motion, "--frames 1001 --overscan 32 --preview -o " + out, status);
    ASSERT_EQ(status, 0) << said;
    const std::string eh = tool_output("exrheader '" + plate + "'", status);
    EXPECT_NE(eh.find("dataWindow (type box2i): (-32 -32) - (1311 751)"), std::string::npos) << eh;
    EXPECT_NE(eh.find("displayWindow (type box2i): (0 0) - (1279 719)"), std::string::npos) << eh;
    auto png = OIIO::ImageInput::open((dir / "preview" / "g.1001.png").string());
    ASSERT_TRUE(png);
    EXPECT_EQ(png->spec().width, 1280);
    EXPECT_EQ(png->spec().height, 720);
    png->close();
    said = render_output(shot_path, motion, "--frames 1001 --overscan 32 --skip-existing -o " + out, status);
    EXPECT_NE(said.find("1 complete plate kept"), std::string::npos) << said;
    said = render_output(shot_path, motion, "--frames 1001 --skip-existing -o " + out, status);
    EXPECT_NE(said.find("rendered again"), std::string::npos) << said;
    EXPECT_NE(tool_output("exrheader '" + plate + "'", status).find("dataWindow (type box2i): (0 0) - (1279 719)"),
              std::string::npos);
    said = render_output(shot_path, motion, "--frames 1001 --overscan -4 -o " + out, status);
    EXPECT_EQ(WEXITSTATUS(status), 2) << said;
    fs::remove_all(dir);
}

// --compression takes every OpenEXR codec, and --dwa-level sets a DWA codec's level: exrheader
// reads both back. A level with a codec that has none is a usage error naming the option; a plate
// of another level is rendered again under --skip-existing.
TEST(RenderTool, CompressionAndDwaLevelReachThePlateHeader) {
    const GrassSway g = grass_sway("dwa");
    ASSERT_TRUE(g.shot);
    const fs::path& dir = g.dir;
    const std::string &shot_path = g.shot_path, &motion = g.motion;
    const std::string out = (dir / "g.####.exr").string(), plate = (dir / "g.1001.exr").string();
    int status = 0;
    std::string said = render_output(shot_path, motion, "--frames 1001 --compression dwab --dwa-level 120 -o " + out, status);
    ASSERT_EQ(status, 0) << said;
    std::string eh = tool_output("exrheader '" + plate + "'", status);
    EXPECT_NE(eh.find("dwaCompressionLevel (type float): 120"), std::string::npos) << eh;
    EXPECT_NE(eh.find("dwa, medium scanline blocks"), std::string::npos) << eh;  // exrheader's name of DWAB
    said = render_output(shot_path, motion, "--frames 1001 --compression dwab --dwa-level 120 --skip-existing -o " + out, status);
    EXPECT_NE(said.find("1 complete plate kept"), std::string::npos) << said;
    said = render_output(shot_path, motion, "--frames 1001 --compression dwab --skip-existing -o " + out, status);
    EXPECT_NE(said.find("rendered again"), std::string::npos) << said;
    EXPECT_NE(tool_output("exrheader '" + plate + "'", status).find("dwaCompressionLevel (type float): 45"), std::string::npos);
    said = render_output(shot_path, motion, "--frames 1001 --compression zips -o " + out, status);
    ASSERT_EQ(status, 0) << said;
    eh = tool_output("exrheader '" + plate + "'", status);
    EXPECT_NE(eh.find("zip, individual scanlines"), std::string::npos) << eh;
    EXPECT_EQ(eh.find("dwaCompressionLevel"), std::string::npos) << eh;
    said = render_output(shot_path, motion, "--frames 1001 --dwa-level 80 -o " + out, status);
    EXPECT_EQ(WEXITSTATUS(status), 2) << said;
    EXPECT_NE(said.find("--dwa-level: applies to the dwaa and dwab compressions, not zip"), std::string::npos) << said;
    fs::remove_all(dir);
}

// --zip-level (or the shot's outputs.zip_level) sets the deflate level: a level-1 plate is larger
// than the default's and reads back the same in every part, so --skip-existing keeps it (the
// render key leaves a lossless setting out). With a codec that does not deflate, or an ACES
// container, it is a usage error naming the option; a shot's level out of 1..9 is the schema's.
TEST(RenderTool, ZipLevelChangesTheFileNotThePixels) {
    const GrassSway g = grass_sway("ziplevel");
    ASSERT_TRUE(g.shot);
    const fs::path& dir = g.dir;
    const std::string &shot_path = g.shot_path, &motion = g.motion;
    const std::string fast = (dir / "fast.####.exr").string(), dflt = (dir / "dflt.####.exr").string();
    int status = 0;
    std::string said = render_output(shot_path, motion, "--frames 1001 --zip-level 1 -o " + fast, status);
    ASSERT_EQ(status, 0) << said;
    said = render_output(shot_path, motion, "--frames 1001 -o " + dflt, status);
    ASSERT_EQ(status, 0) << said;
    const std::string a = expand_frame_pattern(fast, 1001), b = expand_frame_pattern(dflt, 1001);
    EXPECT_GT(fs::file_size(a), fs::file_size(b));
    // oiiotool's own comparison of every part (subimage), pixel for pixel.
    const std::string diff = tool_output("oiiotool -a --diff --fail 0 --failpercent 0 '" + a + "' '" + b + "'", status);
    EXPECT_EQ(WEXITSTATUS(status), 0) << diff;
    EXPECT_EQ(read_plate(a).rgba.pixels, read_plate(b).rgba.pixels);
    said = render_output(shot_path, motion, "--frames 1001 --skip-existing -o " + fast, status);
    EXPECT_NE(said.find("1 complete plate kept"), std::string::npos) << said;
    for (const std::string opts : {"--compression piz --zip-level 2", "--compression pxr24 --zip-level 2"}) {
        said = render_output(shot_path, motion, "--frames 1001 " + opts + " -o " + (dir / "x.####.exr").string(), status);
        EXPECT_EQ(WEXITSTATUS(status), 2) << opts << ": " << said;
        EXPECT_NE(said.find("--zip-level: applies to the zip, zips, dwaa and dwab compressions, not"), std::string::npos) << said;
        EXPECT_FALSE(fs::exists(dir / "x.1001.exr"));
    }
    said = render_output(shot_path, motion, "--frames 1001 --aces-container --zip-level 2 -o " + (dir / "x.####.exr").string(), status);
    EXPECT_EQ(WEXITSTATUS(status), 2) << said;
    EXPECT_NE(said.find("not with --zip-level"), std::string::npos) << said;
    said = render_output(shot_path, motion, "--frames 1001 --zip-level 10 -o " + (dir / "x.####.exr").string(), status);
    EXPECT_EQ(WEXITSTATUS(status), 2) << said;
    // The shot's own level: the same file as the option's; out of range, the schema names it.
    const std::string level1 = example_shot_variant("grass", dir, [](nlohmann::json& doc) { doc["outputs"]["zip_level"] = 1; });
    said = tool_output(std::string(DYNTEX_TOOL) + " inspect " + level1, status);
    EXPECT_NE(said.find("compression: zip, deflate level 1"), std::string::npos) << said;
    said = render_output(level1, motion, "--frames 1001 -o " + (dir / "shot.####.exr").string(), status);
    ASSERT_EQ(status, 0) << said;
    EXPECT_EQ(fs::file_size(dir / "shot.1001.exr"), fs::file_size(a));
    const std::string level0 = example_shot_variant("grass", dir, [](nlohmann::json& doc) { doc["outputs"]["zip_level"] = 0; });
    said = tool_output(std::string(DYNTEX_TOOL) + " inspect " + level0, status);
    EXPECT_EQ(WEXITSTATUS(status), 1) << said;
    EXPECT_NE(said.find("/outputs/zip_level"), std::string::npos) << said;
    fs::remove_all(dir);
}

// A rest render has nothing to blur: under a shot's outputs.shutter_angle it is the sharp rest
// plate, pixel for pixel, with no shutter in its header (it drew the same frame N times, and their
// mean is not always the frame's bytes); --shutter or --layer-vectors with --rest is a usage error.
TEST(RenderTool, ARestRenderIsSharpUnderTheShotsShutter) {
    const fs::path dir = temp_dir("rest_shutter");
    const std::string shutter = example_shot_variant("grass", dir, [](nlohmann::json& doc) { doc["outputs"]["shutter_angle"] = 180; });
    const std::string sharp = (dir / "sharp.####.exr").string(), blurred = (dir / "blurred.####.exr").string();
    ASSERT_EQ(run_tool("render " + kExamples + "/grass/grass.shot.json --rest --frames 1001 --single-part -o " + sharp), 0);
    ASSERT_EQ(run_tool("render " + shutter + " --rest --frames 1001 --single-part -o " + blurred), 0);
    const Plate a = read_plate(expand_frame_pattern(sharp, 1001)), b = read_plate(expand_frame_pattern(blurred, 1001));
    ASSERT_FALSE(a.rgba.pixels.empty());
    EXPECT_EQ(a.rgba.pixels, b.rgba.pixels);
    int status = 0;
    const std::string eh = tool_output("exrheader '" + expand_frame_pattern(blurred, 1001) + "'", status);
    EXPECT_EQ(eh.find("shutterAngle"), std::string::npos) << eh;
    EXPECT_EQ(eh.find("expTime"), std::string::npos) << eh;
    for (const char* opt : {"--shutter 90", "--shutter-samples 4", "--layer-vectors"}) {
        const std::string said = tool_output(std::string(DYNTEX_TOOL) + " render " + shutter + " --rest --frames 1001 " + opt +
                                                 " -o " + (dir / "x.####.exr").string(),
                                             status);
        EXPECT_EQ(WEXITSTATUS(status), 2) << opt << ": " << said;
        EXPECT_NE(said.find(" excludes "), std::string::npos) << said;
        EXPECT_FALSE(fs::exists(dir / "x.1001.exr"));
    }
    fs::remove_all(dir);
}

// A shot's outputs.layer_vectors or outputs.cryptomatte that another setting leaves out of the
// plates (no layer parts, no vectors, a rest render, an ACES container) is said in a note naming
// the shot and its pointer, not dropped unsaid.
TEST(RenderTool, AShotsOutputThatThePlatesCannotHoldIsNoted) {
    const fs::path dir = temp_dir("unheld");
    const std::string no_parts = example_shot_variant("grass", dir, [](nlohmann::json& doc) {
        doc["outputs"]["layer_vectors"] = true;
        doc["outputs"]["layer_parts"] = false;
        doc["outputs"]["cryptomatte"] = true;
    });
    struct Case { std::string options, note; };
    for (const Case& c : std::vector<Case>{
             {"--rest --frames 1001", "/outputs/layer_vectors: these plates have no layer vectors: /outputs/layer_parts false leaves out the layer parts"},
             {"--rest --frames 1001 --aces-container", "/outputs/cryptomatte: these plates have no ID mattes: ACES containers hold the composite alone"}}) {
        int status = 0;
        const std::string said = tool_output(std::string(DYNTEX_TOOL) + " render " + no_parts + " " + c.options + " -o " +
                                                 (dir / "p.####.exr").string(),
                                             status);
        ASSERT_EQ(status, 0) << said;
        EXPECT_NE(said.find("note: " + no_parts + ": " + c.note), std::string::npos) << said;
    }
    fs::remove_all(dir);
}

// --shutter-samples N (or the shot's outputs.shutter_samples): a blurred plate is the mean of N
// sharp frames over the shutter, so another N is another picture and another render key; the
// shot's value and the option's give the same plate, byte for byte; asked for without a shutter,
// or below 2, it is a usage error. The same for --shutter-offset (outputs.shutter_offset).
TEST(RenderTool, ShutterSamplesAndOffsetPlaceTheBlursSharpFrames) {
    const GrassSway g = grass_sway("shutter_samples");
    ASSERT_TRUE(g.shot);
    const fs::path& dir = g.dir;
    auto bytes = [](const fs::path& p) {
        std::ifstream f(p, std::ios::binary);
        return std::string(std::istreambuf_iterator<char>(f), {});
    };
    int status = 0;
    auto render = [&](const std::string& name, const std::string& args) {
        const std::string said =
            render_output(g.shot_path, g.motion, "--frames 1001 " + args + " -o " + (dir / (name + ".####.exr")).string(), status);
        EXPECT_EQ(status, 0) << args << ": " << said;
        return dir / (name + ".1001.exr");
    };
    const fs::path sharp = render("sharp", ""), b8 = render("b8", "--shutter 180"), b8x = render("b8x", "--shutter 180 --shutter-samples 8");
    const fs::path b2 = render("b2", "--shutter 180 --shutter-samples 2");
    const fs::path b2s = render("b2s", "--shutter 180 --set /outputs/shutter_samples=2");
    EXPECT_EQ(bytes(b8), bytes(b8x));  // 8 is the default
    EXPECT_EQ(bytes(b2), bytes(b2s));  // the shot's value is the option's
    const Plate ps = read_plate(sharp.string()), p8 = read_plate(b8.string()), p2 = read_plate(b2.string());
    ASSERT_EQ(p8.rgba.pixels.size(), ps.rgba.pixels.size());
    ASSERT_EQ(p2.rgba.pixels.size(), ps.rgba.pixels.size());
    double d_sharp = 0, d_samples = 0;
    for (std::size_t i = 0; i < ps.rgba.pixels.size(); ++i) {
        d_sharp = std::max(d_sharp, static_cast<double>(std::abs(p8.rgba.pixels[i] - ps.rgba.pixels[i])));
        d_samples = std::max(d_samples, static_cast<double>(std::abs(p8.rgba.pixels[i] - p2.rgba.pixels[i])));
    }
    EXPECT_GT(d_sharp, 0.01);    // the blur shows
    EXPECT_GT(d_samples, 1e-3);  // 2 samples are not 8
    // A blurred loop is still seamless: frame first + N (N frames a loop) is frame first, though
    // half the shutter's samples of frame first lie before the loop's start.
    {
        const long n = std::lround(g.shot->period * g.shot->fps);
        const std::string last = std::to_string(1001 + n);
        const std::string said = render_output(g.shot_path, g.motion, "--frames " + last + " --shutter 180 -o " + (dir / "b8.####.exr").string(), status);
        ASSERT_EQ(status, 0) << said;
        const Plate pn = read_plate((dir / ("b8." + last + ".exr")).string());
        EXPECT_EQ(pn.rgba.pixels, p8.rgba.pixels) << "blurred frame " << last << " is not frame 1001";
        EXPECT_EQ(pn.fwd, p8.fwd);
    }
    // The plates say how they were blurred, in every part, as OpenEXR's and OIIO's tools read
    // them: the exposure (OpenEXR's standard expTime, 180 / 360 / 24 s) and the shutter; a sharp
    // plate has neither.
    std::string eh = tool_output("exrheader '" + b2.string() + "'", status);
    ASSERT_EQ(status, 0) << eh;
    auto count_of = [](const std::string& text, const std::string& what) {
        std::size_t n = 0;
        for (std::size_t k = 0; (k = text.find(what, k)) != std::string::npos; k += what.size()) ++n;
        return n;
    };
    const std::size_t n_parts = count_of(eh, "dyntex:frame (type int)");
    EXPECT_GE(n_parts, 2u) << eh;
    EXPECT_EQ(count_of(eh, "expTime (type float): 0.0208333"), n_parts) << eh;
    EXPECT_EQ(count_of(eh, "dyntex:shutterAngle (type float): 180"), n_parts) << eh;
    EXPECT_EQ(count_of(eh, "dyntex:shutterSamples (type int): 2"), n_parts) << eh;
    EXPECT_EQ(count_of(eh, "dyntex:shutterOffset (type float): 0"), n_parts) << eh;
    const std::string oi = tool_output("oiiotool --info -v '" + b2.string() + "'", status);
    EXPECT_NE(oi.find("ExposureTime: 0.0208333"), std::string::npos) << oi;
    EXPECT_EQ(tool_output("exrheader '" + sharp.string() + "'", status).find("expTime"), std::string::npos);
    const std::string ins = tool_output(std::string(DYNTEX_TOOL) + " inspect --json '" + b2.string() + "'", status);
    const nlohmann::json ij = nlohmann::json::parse(ins);
    EXPECT_EQ(ij["motion_blur"]["shutter_angle"], 180.0) << ins;
    EXPECT_EQ(ij["motion_blur"]["shutter_samples"], 2) << ins;
    EXPECT_EQ(ij["motion_blur"]["shutter_offset"], 0.0) << ins;
    EXPECT_NEAR(ij["motion_blur"]["exposure_s"].get<double>(), 1.0 / 48, 1e-6) << ins;
    // inspect SHOT says how the shot blurs.
    const std::string shot_says = tool_output(std::string(DYNTEX_TOOL) + " inspect '" + g.shot_path +
                                                  "' --set /outputs/shutter_angle=90 --set /outputs/shutter_samples=4",
                                              status);
    EXPECT_NE(shot_says.find("motion blur: 90 degree shutter (centred on the frame), 4 samples"), std::string::npos) << shot_says;
    // Another count is another render: --skip-existing renders the 2-sample plate again for 8.
    std::string said = render_output(g.shot_path, g.motion, "--frames 1001 --shutter 180 --skip-existing -o " + (dir / "b2.####.exr").string(), status);
    EXPECT_EQ(status, 0) << said;
    EXPECT_NE(said.find("rendered again"), std::string::npos) << said;
    EXPECT_EQ(bytes(b2), bytes(b8));
    // --shutter-offset 1 (the shutter opens at the frame time) is another picture and another
    // render; the shot's outputs.shutter_offset is the option.
    const fs::path o1 = render("o1", "--shutter 180 --shutter-offset 1"), o1s = render("o1s", "--shutter 180 --set /outputs/shutter_offset=1");
    EXPECT_EQ(bytes(o1), bytes(o1s));
    EXPECT_NE(bytes(o1), bytes(b8));
    said = render_output(g.shot_path, g.motion, "--frames 1001 --shutter 180 --skip-existing -o " + (dir / "o1.####.exr").string(), status);
    EXPECT_NE(said.find("rendered again"), std::string::npos) << said;
    EXPECT_EQ(bytes(o1), bytes(b8));
    said = render_output(g.shot_path, g.motion, "--frames 1001 --shutter-offset 1 -o " + (dir / "x.####.exr").string(), status);
    EXPECT_EQ(WEXITSTATUS(status), 2) << said;
    EXPECT_NE(said.find("--shutter-offset: applies to a motion-blurred render"), std::string::npos) << said;
    said = render_output(g.shot_path, g.motion, "--frames 1001 --shutter 90 --shutter-offset 1.5 -o " + (dir / "x.####.exr").string(), status);
    EXPECT_EQ(WEXITSTATUS(status), 2) << said;
    // Usage errors: samples without a shutter; fewer than 2 (option and shot).
    said = render_output(g.shot_path, g.motion, "--frames 1001 --shutter-samples 4 -o " + (dir / "x.####.exr").string(), status);
    EXPECT_EQ(WEXITSTATUS(status), 2) << said;
    EXPECT_NE(said.find("--shutter-samples: applies to a motion-blurred render"), std::string::npos) << said;
    said = render_output(g.shot_path, g.motion, "--frames 1001 --shutter 90 --shutter-samples 1 -o " + (dir / "x.####.exr").string(), status);
    EXPECT_EQ(WEXITSTATUS(status), 2) << said;
    said = render_output(g.shot_path, g.motion, "--frames 1001 --shutter 90 --set /outputs/shutter_samples=1 -o " + (dir / "x.####.exr").string(), status);
    EXPECT_EQ(WEXITSTATUS(status), 2) << said;
    EXPECT_NE(said.find("/outputs/shutter_samples"), std::string::npos) << said;
    EXPECT_FALSE(fs::exists(dir / "x.1001.exr"));
    fs::remove_all(dir);
}

// --aces-container (or the shot's outputs.aces_container): ACES containers in ACES2065-1 as
// exrheader reads them (flag, no compression, RGBA half only), whatever the shot's output space;
// --skip-existing keeps them and renders an ordinary plate again; any option the container
// cannot hold is a usage error naming it.
TEST(RenderTool, AcesContainerPlates) {
    const GrassSway g = grass_sway("aces");
    ASSERT_TRUE(g.shot);
    const std::string out = (g.dir / "g.####.exr").string(), plate = (g.dir / "g.1001.exr").string();
    int status = 0;
    std::string said = render_output(g.shot_path, g.motion, "--frames 1001 --single-part -o " + out, status);
    ASSERT_EQ(status, 0) << said;
    said = render_output(g.shot_path, g.motion, "--frames 1001 --aces-container --skip-existing -o " + out, status);
    ASSERT_EQ(status, 0) << said;
    EXPECT_NE(said.find("rendered again"), std::string::npos) << said;
    EXPECT_NE(said.find("ACES containers (SMPTE ST 2065-4): ACES2065-1"), std::string::npos) << said;
    const std::string eh = tool_output("exrheader '" + plate + "'", status);
    for (const char* want : {"file format version: 2, flags 0x0", "acesImageContainerFlag (type int): 1",
                             "compression (type compression): none", "white (0.32168 0.33767)",
                             "oiio:ColorSpace (type string): \"ACES2065-1\"", "R, 16-bit floating-point"})
        EXPECT_NE(eh.find(want), std::string::npos) << want << "\n" << eh;
    EXPECT_EQ(eh.find("forward.u"), std::string::npos) << eh;
    // OpenEXR's own exr2aces, from an ordinary ACEScg plate of the frame (its chromaticities),
    // gives the container's pixels within half rounding: the AP1 -> AP0 conversion agrees.
    const std::string acescg = (g.dir / "cg.1001.exr").string(), converted = (g.dir / "converted.exr").string();
    said = render_output(g.shot_path, g.motion, "--frames 1001 --single-part --no-motion-vectors -o " + (g.dir / "cg.####.exr").string(), status);
    ASSERT_EQ(status, 0) << said;
    said = tool_output("exr2aces '" + acescg + "' '" + converted + "'", status);
    ASSERT_EQ(status, 0) << said;
    auto pixels = [](const std::string& path) {
        std::vector<float> px;
        auto in = OIIO::ImageInput::open(path);
        if (!in) return px;
        px.resize(static_cast<std::size_t>(in->spec().width) * in->spec().height * 4);
        if (!in->read_image(0, 0, 0, 4, OIIO::TypeDesc::FLOAT, px.data())) px.clear();
        return px;
    };
    const std::vector<float> ours = pixels(plate), theirs = pixels(converted);
    ASSERT_EQ(ours.size(), theirs.size());
    ASSERT_FALSE(ours.empty());
    double worst = 0;
    for (std::size_t i = 0; i < ours.size(); ++i)
        worst = std::max(worst, std::abs(ours[i] - theirs[i]) / std::max(1.0, double(std::abs(theirs[i]))));
    EXPECT_LT(worst, 2e-3) << "against exr2aces";
    said = render_output(g.shot_path, g.motion, "--frames 1001 --aces-container --skip-existing -o " + out, status);
    EXPECT_NE(said.find("1 complete plate kept"), std::string::npos) << said;
    for (const char* clash : {"--float", "--compression piz", "--layer-vectors", "--compression dwaa --dwa-level 60"}) {
        said = render_output(g.shot_path, g.motion, std::string("--frames 1001 --aces-container ") + clash + " -o " + out, status);
        EXPECT_EQ(WEXITSTATUS(status), 2) << clash << ": " << said;
        EXPECT_NE(said.find("--aces-container: an ACES container"), std::string::npos) << said;
    }
    // A config without the aces_interchange role cannot say which space is ACES2065-1: the error
    // names the config and the role, and no plate is written.
    std::ifstream in(std::string(DYNTEX_SOURCE_DIR) + "/formats/colour/data/config.ocio");
    std::string text((std::istreambuf_iterator<char>(in)), {});
    const std::size_t role = text.find("  aces_interchange: ACES2065-1\n");
    ASSERT_NE(role, std::string::npos);
    text.erase(role, std::string("  aces_interchange: ACES2065-1\n").size());
    const fs::path cfg = g.dir / "no_aces_role.ocio";
    std::ofstream(cfg) << text;
    said = render_output(g.shot_path, g.motion,
                         "--frames 1002 --aces-container --ocio-config " + cfg.string() + " -o " + out, status);
    EXPECT_EQ(WEXITSTATUS(status), 1) << said;
    EXPECT_NE(said.find(cfg.string() + ": aces_interchange: an ACES container holds ACES2065-1"), std::string::npos) << said;
    EXPECT_FALSE(fs::exists(g.dir / "g.1002.exr"));
    fs::remove_all(g.dir);
}

// --dry-run writes nothing (not even the clearing of a dead render's temporaries) and prints the
// frames it would render as a --frames list: with --skip-existing, those whose plate is missing,
// damaged or of another render. Handed back to --frames, the list completes the sequence, after
// which a dry run finds nothing to do.
TEST(RenderTool, DryRunListsTheFramesToRenderAsAFramesList) {
    const GrassSway g = grass_sway("dryrun");
    ASSERT_TRUE(g.shot);
    const std::string out = (g.dir / "p" / "g.####.exr").string();
    const std::string base = std::string(DYNTEX_TOOL) + " -q render " + g.shot_path + " --motion " + g.motion +
                             " --single-part -o " + out + " ";
    int status = 0;
    // Nothing there yet: every frame asked for, as its list reads.
    EXPECT_EQ(tool_output(base + "--frames 1001-1010,1020-1030x5,1040 --dry-run", status), "1001-1010,1020-1030x5,1040\n");
    EXPECT_FALSE(fs::exists(g.dir / "p"));
    ASSERT_EQ(tool_output(base + "--frames 1001-1008", status), "");
    ASSERT_EQ(status, 0);
    fs::remove(expand_frame_pattern(out, 1003));
    const std::string damaged = expand_frame_pattern(out, 1006);
    fs::resize_file(damaged, fs::file_size(damaged) / 2);
    // What a render killed half way leaves: a hidden temporary named after a process that is gone.
    std::string dead = tool_output("sh -c 'echo $$'", status);
    dead = dead.substr(0, dead.find('\n'));
    const fs::path stale = g.dir / "p" / (".g.1003.tmp-" + dead + "-0.exr");
    { std::ofstream(stale) << "half a plate"; }
    auto listing = [&] {
        std::vector<std::string> names;
        for (const auto& e : fs::directory_iterator(g.dir / "p")) names.push_back(e.path().filename().string());
        std::sort(names.begin(), names.end());
        return names;
    };
    const auto before = listing();
    const std::string todo = tool_output(base + "--frames 1001-1010 --skip-existing --dry-run", status);
    ASSERT_EQ(status, 0);
    EXPECT_EQ(todo, "1003,1006,1009-1010\n");
    EXPECT_EQ(listing(), before) << "a dry run writes and removes nothing";
    // The reasons, on stderr.
    const std::string said = render_output(g.shot_path, g.motion, "--single-part -o " + out + " --frames 1001-1010 --skip-existing --dry-run", status);
    EXPECT_NE(said.find("3 frames without a plate: 1003,1009-1010"), std::string::npos) << said;
    EXPECT_NE(said.find("1 frame with a damaged or incomplete plate"), std::string::npos) << said;
    EXPECT_NE(said.find("would render 4 frames of 10; nothing written"), std::string::npos) << said;
    // Handed back, the list completes the sequence (and the real render clears the temporary).
    ASSERT_EQ(tool_output(base + "--skip-existing --frames " + todo.substr(0, todo.size() - 1), status), "");
    ASSERT_EQ(status, 0);
    EXPECT_FALSE(fs::exists(stale)) << stale;
    EXPECT_EQ(tool_output(base + "--frames 1001-1010 --skip-existing --dry-run", status), "");
    EXPECT_EQ(status, 0);
    fs::remove_all(g.dir);
}

// outputs.metadata and --metadata NAME=VALUE put the pipeline's string attributes in every part
// of every plate (the command line's over the shot's), as exrheader reads them; they are part of
// the render key; a name dyntex writes itself is the shot's error at its pointer, or a usage error.
TEST(RenderTool, MetadataReachesEveryPartOfThePlates) {
    const fs::path dir = temp_dir("metadata");
    const std::string shot_path = example_shot_variant("grass", dir, [](nlohmann::json& doc) {
        doc["outputs"]["metadata"] = {{"studio:shot", "sq010_sh020"}, {"owner", "Studio"}};
    });
    const std::string out = (dir / "g.####.exr").string(), plate = (dir / "g.1001.exr").string();
    int status = 0;
    std::string said = tool_output(std::string(DYNTEX_TOOL) + " render --metadata studio:version=v003 --metadata owner=Me " +
                                       shot_path + " --rest --frames 1001 -o " + out,
                                   status);
    ASSERT_EQ(status, 0) << said;
    const std::string eh = tool_output("exrheader '" + plate + "'", status);
    const std::size_t parts = [&] {
        std::size_t n = 0;
        for (std::size_t at = 0; (at = eh.find("\n part ", at)) != std::string::npos; ++at) ++n;  // " part 3:"
        return std::max<std::size_t>(n, 1);
    }();
    EXPECT_GT(parts, 1u) << eh;
    for (const char* want : {"studio:shot (type string): \"sq010_sh020\"", "studio:version (type string): \"v003\"",
                             "owner (type string): \"Me\""}) {
        std::size_t n = 0;
        for (std::size_t at = 0; (at = eh.find(want, at)) != std::string::npos; ++at) ++n;
        EXPECT_EQ(n, parts) << want << "\n" << eh;
    }
    said = tool_output(std::string(DYNTEX_TOOL) + " render " + shot_path + " --rest --frames 1001 --skip-existing -o " + out, status);
    EXPECT_NE(said.find("rendered again"), std::string::npos) << "other metadata, another render: " << said;
    for (const char* bad : {"--metadata software=me", "--metadata dyntex:frame=1", "--metadata novalue", "--metadata 9lives=x"}) {
        said = tool_output(std::string(DYNTEX_TOOL) + " render " + shot_path + " --rest --frames 1001 -o " + out + " " + bad, status);
        EXPECT_EQ(WEXITSTATUS(status), 2) << bad << ": " << said;
        EXPECT_NE(said.find(bad), std::string::npos) << said;
    }
    // One name twice on the command line is a typo, not an order (the shot's is overridden once).
    said = tool_output(std::string(DYNTEX_TOOL) + " render " + shot_path + " --rest --frames 1001 -o " + out +
                           " --metadata owner=A --metadata owner=B",
                       status);
    EXPECT_EQ(WEXITSTATUS(status), 2) << said;
    EXPECT_NE(said.find("--metadata owner=B: 'owner' is given twice (--metadata owner=A before it)"), std::string::npos) << said;
    const std::string reserved = example_shot_variant("grass", dir, [](nlohmann::json& doc) {
        doc["outputs"]["metadata"] = {{"timeCode", "00:00:00:00"}};
    });
    said = tool_output(std::string(DYNTEX_TOOL) + " render " + reserved + " --rest --frames 1001 -o " + out, status);
    EXPECT_EQ(WEXITSTATUS(status), 1) << said;
    EXPECT_NE(said.find(reserved + ": /outputs/metadata/timeCode: is an attribute dyntex or OpenEXR writes itself"), std::string::npos)
        << said;
    fs::remove_all(dir);
}

// Cryptomatte ID mattes in the plates, read back as a compositor's Cryptomatte node decodes them
// (the id from the manifest's hex, the matte = the shares of that id over the ranks): each
// layer's matte is its own layer part's alpha under the parts above it, and they add up to the
// composite's alpha.
TEST(RenderTool, CryptomatteMattesAreTheLayersShares) {
    const GrassSway g = grass_sway("cryptomatte");
    ASSERT_TRUE(g.shot);
    const std::string out = (g.dir / "g.####.exr").string(), plate = (g.dir / "g.1001.exr").string();
    int status = 0;
    std::string said = render_output(g.shot_path, g.motion, "--frames 1001 --cryptomatte --layer-vectors -o " + out, status);
    ASSERT_EQ(status, 0) << said;
    auto in = OIIO::ImageInput::open(plate);
    ASSERT_TRUE(in);
    const OIIO::ImageSpec s = in->spec();
    const std::string key = "cryptomatte/" + cryptomatte_key(kCryptomatteType) + "/";
    EXPECT_EQ(s.get_string_attribute(key + "name"), "CryptoLayer");
    const nlohmann::json manifest = nlohmann::json::parse(s.get_string_attribute(key + "manifest", "{}"));
    const std::vector<std::string> layers = {"background", "grass_back", "grass_front"};  // bottom to top
    ASSERT_EQ(manifest.size(), layers.size()) << manifest.dump();
    std::vector<std::uint32_t> id_bits;
    for (const std::string& l : layers) {
        ASSERT_TRUE(manifest.contains(l)) << manifest.dump();
        id_bits.push_back(static_cast<std::uint32_t>(std::stoul(manifest[l].get<std::string>(), nullptr, 16)));
    }
    std::vector<float> all(static_cast<std::size_t>(s.width) * s.height * s.nchannels);
    ASSERT_TRUE(in->read_image(0, 0, 0, s.nchannels, OIIO::TypeDesc::FLOAT, all.data()));
    std::vector<int> ch;  // id, share of ranks 0..5
    for (int set = 0; set < 3; ++set)
        for (const char* c : {"R", "G", "B", "A"}) {
            ch.push_back(s.channelindex("CryptoLayer0" + std::to_string(set) + "." + c));
            ASSERT_GE(ch.back(), 0) << set << c;
            EXPECT_EQ(s.channelformat(ch.back()), OIIO::TypeDesc::FLOAT);
        }
    std::vector<LayerPart> parts;
    for (const std::string& l : layers) parts.push_back(read_layer_part(plate, l));
    const int A = s.channelindex("A");
    double worst_sum = 0, worst_matte = 0;
    std::size_t edge = 0;
    for (int y = 0; y < s.height; ++y)
        for (int x = 0; x < s.width; ++x) {
            const std::size_t i = static_cast<std::size_t>(y) * s.width + x;
            const float* px = &all[i * s.nchannels];
            float sum = 0;
            std::vector<float> matte(layers.size(), 0.0f);
            for (int r = 0; r < 6; ++r) {
                const float id = px[ch[static_cast<std::size_t>(2 * r)]], share = px[ch[static_cast<std::size_t>(2 * r + 1)]];
                sum += share;
                std::uint32_t b = 0;
                std::memcpy(&b, &id, 4);
                for (std::size_t l = 0; l < layers.size(); ++l)
                    if (share > 0 && b == id_bits[l]) matte[l] += share;
            }
            worst_sum = std::max(worst_sum, static_cast<double>(std::abs(sum - px[A])));
            float above = 1.0f;  // what the parts above let through
            for (std::size_t l = layers.size(); l-- > 0;) {
                const float a = parts[l].rgba.empty() ? 0.0f : parts[l].rgba[i * 4 + 3];
                worst_matte = std::max(worst_matte, static_cast<double>(std::abs(matte[l] - a * above)));
                edge += l == 2 && a > 0.02f && a < 0.98f;
                above *= 1.0f - a;
            }
        }
    EXPECT_LT(worst_sum, 2e-3);    // the composite's alpha is half
    EXPECT_LT(worst_matte, 2e-3);  // so are the parts'
    EXPECT_GT(edge, 100u) << "the grass blades' anti-aliased edges are tested";
    const std::string eh = tool_output("exrheader '" + plate + "'", status);
    EXPECT_NE(eh.find("CryptoLayer02.A, 32-bit floating-point"), std::string::npos) << eh;
    const std::string shown = tool_output(std::string(DYNTEX_TOOL) + " inspect '" + plate + "'", status);
    EXPECT_NE(shown.find("ID mattes Cryptomatte CryptoLayer, 6 ranks: background, grass_back, grass_front"), std::string::npos)
        << shown;
    // Without ID mattes the plate is another render's; fewer ranks, fewer channel sets.
    said = render_output(g.shot_path, g.motion, "--frames 1001 --layer-vectors --skip-existing -o " + out, status);
    EXPECT_EQ(status, 0) << said;
    EXPECT_NE(said.find("rendered again"), std::string::npos) << said;
    said = render_output(g.shot_path, g.motion, "--frames 1001 --cryptomatte-ranks 2 -o " + out, status);
    ASSERT_EQ(status, 0) << said;
    const std::string two = tool_output("exrheader '" + plate + "'", status);
    EXPECT_NE(two.find("CryptoLayer00.A"), std::string::npos) << two;
    EXPECT_EQ(two.find("CryptoLayer01.R"), std::string::npos) << two;
    // An ACES container holds R, G, B, A only.
    said = render_output(g.shot_path, g.motion, "--frames 1001 --cryptomatte --aces-container -o " + out, status);
    EXPECT_EQ(WEXITSTATUS(status), 2) << said;
    EXPECT_NE(said.find("--cryptomatte"), std::string::npos) << said;
    // Layers in a group are named by its path, for a Cryptomatte node's "meadow/*" (the grass's
    // layer manifest with both grass layers in a group "meadow").
    const std::string src = kExamples + "/grass/layers/manifest.json";
    nlohmann::json layers_doc = nlohmann::json::parse(std::ifstream(src));
    for (auto& l : layers_doc["layers"]) {
        l["file"] = kExamples + "/grass/layers/" + l["file"].get<std::string>();
        if (l["name"] != "background") l["group"] = "meadow";
    }
    std::ofstream(g.dir / "layers.json") << layers_doc.dump();
    const std::string grouped = example_shot_variant("grass", g.dir, [&](nlohmann::json& doc) {
        doc["layers"] = {{"manifest", (g.dir / "layers.json").string()}};
        doc["outputs"]["cryptomatte"] = true;
    });
    said = tool_output(std::string(DYNTEX_TOOL) + " render " + grouped + " --rest --frames 1001 --single-part -o " + out, status);
    ASSERT_EQ(status, 0) << said;
    auto in2 = OIIO::ImageInput::open(plate);
    ASSERT_TRUE(in2);
    const nlohmann::json m2 = nlohmann::json::parse(in2->spec().get_string_attribute(key + "manifest", "{}"));
    std::vector<std::string> names;
    for (const auto& [n, hex] : m2.items()) {
        names.push_back(n);
        EXPECT_EQ(hex, cryptomatte_hex(cryptomatte_id(n)));
    }
    EXPECT_EQ(names, (std::vector<std::string>{"background", "meadow/grass_back", "meadow/grass_front"})) << m2.dump();
    fs::remove_all(g.dir);
}

// --timecode (or outputs.timecode) puts the edit's time code on the plates: the start frame's
// label, each later frame one more, as OpenEXR's exrheader reads it; another time code is another
// render; a label out of range is the shot's error at its pointer or a usage error.
TEST(RenderTool, TimecodePutsTheEditsTimeCodeOnThePlates) {
    const fs::path dir = temp_dir("timecode");
    const std::string shot_path = kExamples + "/grass/grass.shot.json", out = (dir / "g.####.exr").string();
    ASSERT_EQ(run_tool("render " + shot_path + " --rest --frames 1001-1002 --single-part --timecode 01:00:00:00 -o " + out), 0);
    int status = 0;
    auto time_of = [&](const std::string& frame) {
        const std::string eh = tool_output("exrheader '" + (dir / ("g." + frame + ".exr")).string() + "'", status);
        const std::size_t at = eh.find("    time ");
        return at == std::string::npos ? eh : eh.substr(at + 9, 11);
    };
    EXPECT_EQ(time_of("1001"), "01:00:00:00");
    EXPECT_EQ(time_of("1002"), "01:00:00:01");
    const std::string shot_tc =
        example_shot_variant("grass", dir, [](nlohmann::json& doc) { doc["outputs"]["timecode"] = "00:59:59:23"; });
    std::string said = tool_output(std::string(DYNTEX_TOOL) + " render " + shot_tc +
                                       " --rest --frames 1001-1002 --single-part --skip-existing -o " + out,
                                   status);
    ASSERT_EQ(status, 0) << said;
    EXPECT_NE(said.find("rendered again"), std::string::npos) << said;
    EXPECT_EQ(time_of("1001"), "00:59:59:23");
    EXPECT_EQ(time_of("1002"), "01:00:00:00");
    // inspect PLATE.exr says the same, with what else the plate holds.
    said = tool_output(std::string(DYNTEX_TOOL) + " inspect --json '" + (dir / "g.1002.exr").string() + "'", status);
    ASSERT_EQ(status, 0) << said;
    const nlohmann::json info = nlohmann::json::parse(said);
    EXPECT_EQ(info["timecode"], "01:00:00:00");
    EXPECT_EQ(info["frame"], 1002);
    EXPECT_EQ(info["fps"], 24.0);
    EXPECT_EQ(info["compression"], "zip");
    EXPECT_EQ(info["colour_space"], "ACEScg");
    ASSERT_EQ(info["parts"].size(), 1u);
    EXPECT_EQ(info["parts"][0]["name"], "composite");
    EXPECT_EQ(info["parts"][0]["channels"][0], "A (half)");
    EXPECT_EQ(info["display_window"], nlohmann::json::array({0, 0, 1279, 719}));
    std::ofstream(dir / "not.exr") << "not an image";
    said = tool_output(std::string(DYNTEX_TOOL) + " inspect '" + (dir / "not.exr").string() + "'", status);
    EXPECT_EQ(WEXITSTATUS(status), 1) << said;
    EXPECT_NE(said.find((dir / "not.exr").string() + ": cannot read it as OpenEXR"), std::string::npos) << said;
    const std::string bad = example_shot_variant("grass", dir, [](nlohmann::json& doc) { doc["outputs"]["timecode"] = "00:00:61:00"; });
    said = tool_output(std::string(DYNTEX_TOOL) + " render " + bad + " --rest --frames 1001 -o " + out, status);
    EXPECT_EQ(WEXITSTATUS(status), 1) << said;
    EXPECT_NE(said.find(bad + ": /outputs/timecode: hours 0-23, minutes and seconds 0-59"), std::string::npos) << said;
    said = tool_output(std::string(DYNTEX_TOOL) + " render " + shot_path + " --rest --frames 1001 --timecode 10:00 -o " + out, status);
    EXPECT_EQ(WEXITSTATUS(status), 2) << said;
    EXPECT_NE(said.find("--timecode 10:00"), std::string::npos) << said;
    fs::remove_all(dir);
}

// A shot may name its spaces by role ("scene_linear", "aces_interchange"): the plates name the
// space the role stands for in this config, which means the same in any other.
TEST(RenderTool, RolesAreWrittenAsTheSpacesTheyName) {
    const fs::path dir = temp_dir("roles");
    const std::string shot_path = example_shot_variant("grass", dir, [](nlohmann::json& doc) {
        doc["colour"]["working_space"] = "scene_linear";
        doc["colour"]["output_space"] = "aces_interchange";
    });
    const std::string out = (dir / "g.####.exr").string();
    ASSERT_EQ(run_tool("render " + shot_path + " --rest --frames 1001 --single-part -o " + out), 0);
    int status = 0;
    const std::string eh = tool_output("exrheader '" + expand_frame_pattern(out, 1001) + "'", status);
    EXPECT_NE(eh.find("oiio:ColorSpace (type string): \"ACES2065-1\""), std::string::npos) << eh;
    EXPECT_NE(eh.find("red   (0.7347 0.2653)"), std::string::npos) << eh;
    fs::remove_all(dir);
}

// --burn-in draws the shot's name and frame number into the previews' bottom-left corner and
// nowhere else: the plates are the same bytes, the previews differ from plain ones only in that
// corner, and two frames of the same (rest) picture differ there by their numbers.
// --view (and --display) switch the previews' OCIO view for one render: the bundled config's
// Raw view writes the plate's own values, 8-bit; a kept plate's Standard preview is made again;
// a view the display lacks is a usage error naming it and listing the views.
TEST(RenderTool, PreviewsTakeAnotherViewOrLook) {
    const fs::path dir = temp_dir("view");
    const std::string shot_path = kExamples + "/grass/grass.shot.json", out = (dir / "g.####.exr").string();
    const fs::path png = dir / "preview" / "g.1001.png";
    ASSERT_EQ(run_tool("render " + shot_path + " --rest --frames 1001 --single-part --preview -o " + out), 0);
    auto pixels = [](const fs::path& p) {
        std::vector<unsigned char> px;
        auto in = OIIO::ImageInput::open(p.string());
        if (!in) return px;
        px.resize(static_cast<std::size_t>(in->spec().width) * in->spec().height * 4);
        if (!in->read_image(0, 0, 0, 4, OIIO::TypeDesc::UINT8, px.data())) px.clear();
        return px;
    };
    const auto standard = pixels(png);
    ASSERT_FALSE(standard.empty());
    ASSERT_EQ(run_tool("render " + shot_path + " --rest --frames 1001 --single-part --skip-existing --view Raw -o " + out +
                       " --preview"),
              0);
    EXPECT_EQ(preview_png_key(png.string()).find(" / Raw") != std::string::npos, true) << preview_png_key(png.string());
    const auto raw = pixels(png);
    ASSERT_EQ(raw.size(), standard.size());
    const Plate plate = read_plate((dir / "g.1001.exr").string());
    ASSERT_EQ(plate.rgba.pixels.size(), raw.size());
    long opaque = 0, differ = 0;
    double worst = 0;
    for (std::size_t i = 0; i < raw.size(); i += 4) {
        if (plate.rgba.pixels[i + 3] < 1.0f) continue;
        ++opaque;
        for (int c = 0; c < 3; ++c) {
            const double want = std::round(std::clamp(static_cast<double>(plate.rgba.pixels[i + c]), 0.0, 1.0) * 255);
            worst = std::max(worst, std::abs(raw[i + c] - want));
            differ += raw[i + c] != standard[i + c];
        }
    }
    EXPECT_GT(opaque, 1000);
    EXPECT_LE(worst, 1.0) << "Raw: the plate's ACEScg values, 8-bit";
    EXPECT_GT(differ, opaque / 2) << "the Standard view encodes them for the sRGB display";
    int status = 0;
    std::string said = tool_output(std::string(DYNTEX_TOOL) + " render " + shot_path +
                                       " --rest --frames 1001 --preview --view Nope -o " + out,
                                   status);
    EXPECT_EQ(WEXITSTATUS(status), 2) << said;
    EXPECT_NE(said.find("--view Nope"), std::string::npos) << said;
    EXPECT_NE(said.find("'Raw'"), std::string::npos) << "the views it has: " << said;

    // An OCIO look (a show LUT): the bundled config with a look "half" (a CDL slope of 0.5 in
    // ACEScg), through the Raw view, makes the previews half the plate's values, from the command
    // line or the shot's colour.look; a look the config lacks is a usage error listing its looks.
    const fs::path config = dir / "looks.ocio";
    {
        std::ifstream in(std::string(DYNTEX_SOURCE_DIR) + "/formats/colour/data/config.ocio");
        std::ofstream o(config);
        o << in.rdbuf() << "\nlooks:\n  - !<Look>\n    name: half\n    process_space: ACEScg\n"
          << "    transform: !<CDLTransform> {slope: [0.5, 0.5, 0.5]}\n";
    }
    const std::string looked = example_shot_variant("grass", dir, [](nlohmann::json& doc) { doc["colour"]["look"] = "half"; });
    for (const std::string& how : {" --look half " + shot_path, " " + looked}) {
        ASSERT_EQ(run_tool("render --ocio-config " + config.string() + " --rest --frames 1001 --single-part --skip-existing --preview " +
                           "--view Raw -o " + out + how),
                  0)
            << how;
        const auto halved = pixels(png);
        ASSERT_EQ(halved.size(), raw.size());
        double off = 0;
        for (std::size_t i = 0; i < raw.size(); i += 4) {
            if (plate.rgba.pixels[i + 3] < 1.0f) continue;
            for (int c = 0; c < 3; ++c)
                off = std::max(off, std::abs(halved[i + c] - std::round(std::clamp(0.5 * plate.rgba.pixels[i + c], 0.0, 1.0) * 255)));
        }
        EXPECT_LE(off, 1.0) << how;
    }
    said = tool_output(std::string(DYNTEX_TOOL) + " render --ocio-config " + config.string() + " " + shot_path +
                           " --rest --frames 1001 --preview --look nope -o " + out,
                       status);
    EXPECT_EQ(WEXITSTATUS(status), 2) << said;
    EXPECT_NE(said.find("--look nope"), std::string::npos) << said;
    EXPECT_NE(said.find("'half'"), std::string::npos) << "the looks it has: " << said;
    // Without previews a display, view or look would change nothing (the plates never carry
    // one): a usage error before any work, from render and from run.
    const fs::path none = dir / "none";
    for (const std::string& opt : {std::string("--look half"), std::string("--view Raw"), std::string("--display sRGB")})
        for (const std::string& cmd : {"render " + shot_path + " --rest --frames 1001 -o " + (none / "g.####.exr").string(),
                                      "run " + shot_path + " --frames 1001 --no-gltf --no-usd --output-dir " + none.string()}) {
            said = tool_output(std::string(DYNTEX_TOOL) + " " + cmd + " --ocio-config " + config.string() + " " + opt, status);
            EXPECT_EQ(WEXITSTATUS(status), 2) << cmd << " " << opt << ": " << said;
            EXPECT_NE(said.find(opt + ": applies to the previews: add --preview"), std::string::npos) << said;
            EXPECT_FALSE(fs::exists(none)) << cmd << " " << opt;
        }
    const std::string bad = example_shot_variant("grass", dir, [](nlohmann::json& doc) { doc["colour"]["look"] = "nope"; });
    said = tool_output(std::string(DYNTEX_TOOL) + " render --ocio-config " + config.string() + " " + bad +
                           " --rest --frames 1001 --preview -o " + out,
                       status);
    EXPECT_EQ(WEXITSTATUS(status), 1) << said;
    EXPECT_NE(said.find(bad + ": /colour/look: look 'nope' is not in the OCIO config"), std::string::npos) << said;
    fs::remove_all(dir);
}

TEST(RenderTool, BurnInMarksThePreviewsOnly) {
    const fs::path dir = temp_dir("burnin");
    const std::string shot_path = kExamples + "/grass/grass.shot.json";
    for (const char* side : {"plain", "burnt"})
        ASSERT_EQ(run_tool("render " + shot_path + " --rest --frames 1001-1002 --single-part " +
                           (std::string(side) == "burnt" ? "--burn-in" : "--preview") + " -o " +
                           (dir / side / "g.####.exr").string()),
                  0)
            << side;
    auto bytes = [](const fs::path& p) {
        std::ifstream in(p, std::ios::binary);
        return std::string(std::istreambuf_iterator<char>(in), {});
    };
    EXPECT_EQ(bytes(dir / "plain" / "g.1001.exr"), bytes(dir / "burnt" / "g.1001.exr")) << "the plates carry no burn-in";
    auto pixels = [](const fs::path& p, int& w, int& h) {
        std::vector<unsigned char> px;
        auto in = OIIO::ImageInput::open(p.string());
        if (!in) return px;
        w = in->spec().width;
        h = in->spec().height;
        px.resize(static_cast<std::size_t>(w) * h * 4);
        if (!in->read_image(0, 0, 0, 4, OIIO::TypeDesc::UINT8, px.data())) px.clear();
        return px;
    };
    int w = 0, h = 0;
    const auto plain = pixels(dir / "plain" / "preview" / "g.1001.png", w, h);
    const auto burnt = pixels(dir / "burnt" / "preview" / "g.1001.png", w, h);
    const auto burnt2 = pixels(dir / "burnt" / "preview" / "g.1002.png", w, h);
    ASSERT_FALSE(plain.empty());
    ASSERT_EQ(plain.size(), burnt.size());
    ASSERT_EQ(burnt.size(), burnt2.size());
    const int size = std::max(12, h / 28);
    long outside = 0, inside = 0, white = 0, numbers = 0;
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const std::size_t i = (static_cast<std::size_t>(y) * w + x) * 4;
            const bool corner = x < w / 2 && y >= h - 2 * size;
            const bool differs = !std::equal(&plain[i], &plain[i] + 4, &burnt[i]);
            (corner ? inside : outside) += differs;
            white += corner && burnt[i] == 255 && burnt[i + 1] == 255 && burnt[i + 2] == 255;
            numbers += !std::equal(&burnt[i], &burnt[i] + 4, &burnt2[i]);
        }
    EXPECT_EQ(outside, 0) << "nothing drawn outside the corner";
    EXPECT_GT(inside, 100) << "the text is drawn";
    EXPECT_GT(white, 50) << "in white";
    EXPECT_GT(numbers, 10) << "1001 and 1002 read differently";
    // --skip-existing keeps the plates and makes again the previews another burn-in (or display,
    // view) made, from the plates; previews that are this render's it leaves alone.
    const fs::path kept_png = dir / "plain" / "preview" / "g.1001.png";
    EXPECT_EQ(preview_png_key(kept_png.string()).find("burn-in"), std::string::npos);
    const std::string again = "render " + shot_path + " --rest --frames 1001-1002 --single-part --burn-in --skip-existing -o " +
                              (dir / "plain" / "g.####.exr").string();
    ASSERT_EQ(run_tool(again), 0);
    EXPECT_NE(preview_png_key(kept_png.string()).find("burn-in"), std::string::npos);
    const auto remade = pixels(kept_png, w, h);
    ASSERT_EQ(remade.size(), plain.size());
    EXPECT_NE(remade, plain) << "the kept plate's preview now has the burn-in";
    const auto stamp = fs::last_write_time(kept_png);
    ASSERT_EQ(run_tool(again), 0);
    EXPECT_EQ(fs::last_write_time(kept_png), stamp) << "a preview of this render is not written again";
    fs::remove_all(dir);
}

// Ctrl-C (SIGINT) or a farm's SIGTERM stops a render: it removes the plates it was still writing
// (hidden temporaries) and exits 128 + the signal, saying so; the finished plates are whole.
TEST(RenderTool, AnInterruptedRenderRemovesItsUnfinishedPlates) {
    const std::string shot_path = kExamples + "/grass/grass.shot.json";
    Result<ShotData> shot = load_shot(shot_path);
    ASSERT_TRUE(shot) << shot.error().to_string();
    for (const int sig : {SIGINT, SIGTERM}) {
        const fs::path dir = temp_dir("interrupt" + std::to_string(sig));
        const std::string motion = write_sway_motion(shot.value(), dir, 0.03);
        const std::string out = (dir / "plates" / "grass.%04d.exr").string();
        const std::string log = (dir / "stderr.txt").string();
        std::vector<std::string> args = {DYNTEX_TOOL, "-q", "-j", "2", "render", shot_path, "--motion", motion,
                                         "--frames", "1001-1100", "-o", out};
        std::vector<char*> argv;
        for (auto& a : args) argv.push_back(a.data());
        argv.push_back(nullptr);
        posix_spawn_file_actions_t fa;
        posix_spawn_file_actions_init(&fa);
        posix_spawn_file_actions_addopen(&fa, 2, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        pid_t pid = 0;
        ASSERT_EQ(posix_spawn(&pid, DYNTEX_TOOL, &fa, nullptr, argv.data(), environ), 0);
        posix_spawn_file_actions_destroy(&fa);
        // Stop it once some plates are done and another is being written.
        auto count = [&](bool hidden) {
            int k = 0;
            if (fs::exists(dir / "plates"))
                for (const auto& e : fs::directory_iterator(dir / "plates"))
                    k += (e.path().filename().string().find(".tmp-") != std::string::npos) == hidden;
            return k;
        };
        const auto t0 = std::chrono::steady_clock::now();
        while ((count(false) < 2 || count(true) == 0) && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(120))
            std::this_thread::sleep_for(std::chrono::milliseconds(2));
        ASSERT_GT(count(true), 0) << "no plate was being written";
        ::kill(pid, sig);
        int status = 0;
        ::waitpid(pid, &status, 0);
        ASSERT_TRUE(WIFEXITED(status)) << "the render died of the signal instead of stopping";
        EXPECT_EQ(WEXITSTATUS(status), 128 + sig);
        const int plates = count(false);
        EXPECT_LT(plates, 100) << "the render finished before it could be stopped";
        EXPECT_EQ(count(true), 0) << "an unfinished plate was left";
        std::ifstream in(log);
        const std::string err((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
        EXPECT_NE(err.find(std::string("dyntex: stopped by ") + (sig == SIGINT ? "SIGINT" : "SIGTERM") + "; removed "),
                  std::string::npos)
            << err;
        PlateExpectation ex;
        ex.width = 1280;
        ex.height = 720;
        ex.part_names = plate_part_names({"background", "grass_back", "grass_front"}, false);
        for (const auto& e : fs::directory_iterator(dir / "plates"))
            EXPECT_TRUE(check_plate(e.path().string(), ex)) << e.path() << " is not a whole plate";
        fs::remove_all(dir);
    }
}

// A frame named twice ("1002,1001-1002": a re-render of 1002 typed into the list) is rendered
// once: it was rendered twice, two workers writing one plate.
TEST(RenderTool, AFrameNamedTwiceIsRenderedOnce) {
    const fs::path dir = temp_dir("twice");
    const std::string out = (dir / "p.####.exr").string();
    int status = 0;
    const std::string said = tool_output(std::string(DYNTEX_TOOL) + " -j 2 render " + kExamples +
                                             "/grass/grass.shot.json --rest --single-part --frames 1002,1001-1002 -o " + out,
                                         status);
    ASSERT_EQ(status, 0) << said;
    EXPECT_NE(said.find("render: wrote 2 plates"), std::string::npos) << said;
    EXPECT_NE(said.find("render 2/2\n"), std::string::npos) << said;
    EXPECT_TRUE(fs::exists(expand_frame_pattern(out, 1001)));
    EXPECT_TRUE(fs::exists(expand_frame_pattern(out, 1002)));
    fs::remove_all(dir);
}

TEST(RenderTool, BadArgumentsAreUsageErrors) {
    const std::string shot_path = kExamples + "/grass/grass.shot.json";
    EXPECT_EQ(run_tool("render " + shot_path + " --rest --frames 10-5"), 2);
    EXPECT_EQ(run_tool("render " + shot_path + " --rest --frames 1-2147483647"), 2);  // a typo, not a shot
    EXPECT_EQ(run_tool("render " + shot_path + " --rest --frames 99999999999"), 2);
    EXPECT_EQ(run_tool("render " + shot_path + " --rest --frames 1001-1009x0"), 2);
    EXPECT_EQ(run_tool("render " + shot_path + " --rest --frames 1001x2"), 2);
    EXPECT_EQ(run_tool("render " + shot_path + " --rest --compression lzw"), 2);
    EXPECT_EQ(run_tool("render " + shot_path + " --rest --dwa-level 0"), 2);
    EXPECT_EQ(run_tool("render " + shot_path), 2);  // no motion and not --rest
    EXPECT_EQ(run_tool("render /nonexistent.shot.json --rest"), 1);
}

TEST(RenderTool, PlateBytesDoNotDependOnTheThreadCount) {
    const fs::path dir = temp_dir("threads");
    const std::string shot_path = kExamples + "/grass/grass.shot.json";
    Result<ShotData> shot = load_shot(shot_path);
    ASSERT_TRUE(shot) << shot.error().to_string();
    const std::string motion = write_sway_motion(shot.value(), dir, 0.05);
    const std::string frames = std::to_string(shot->start_frame) + "-" + std::to_string(shot->start_frame + 2);
    for (const char* j : {"1", "2"})
        ASSERT_EQ(run_tool(std::string("-j ") + j + " render " + shot_path + " --motion " + motion + " --frames " + frames +
                           " -o " + (dir / j / "g.####.exr").string()),
                  0);
    auto bytes = [](const fs::path& p) {
        std::ifstream in(p, std::ios::binary);
        return std::string(std::istreambuf_iterator<char>(in), {});
    };
    // -j 2 under a memory limit too small for two frames at once renders one at a time, says
    // so, and writes the same bytes.
    int status = -1;
    const std::string limited = tool_output(std::string(DYNTEX_TOOL) + " -j 2 render " + shot_path + " --motion " + motion +
                                                " --frames " + frames + " --memory-limit 1MB -o " + (dir / "m" / "g.####.exr").string(),
                                            status);
    ASSERT_EQ(status, 0) << limited;
    EXPECT_NE(limited.find("render: 1 frame at a time, not 2: each holds ~"), std::string::npos) << limited;
    EXPECT_NE(limited.find("under --memory-limit"), std::string::npos) << limited;
    for (int f = shot->start_frame; f <= shot->start_frame + 2; ++f) {
        const std::string name = expand_frame_pattern("g.####.exr", f);
        const std::string a = bytes(dir / "1" / name), b = bytes(dir / "2" / name), m = bytes(dir / "m" / name);
        EXPECT_FALSE(a.empty());
        EXPECT_TRUE(a == b) << name;
        EXPECT_TRUE(a == m) << name;
    }
    EXPECT_EQ(run_tool("render " + shot_path + " --motion " + motion + " --memory-limit lots"), 2);
    fs::remove_all(dir);
}

// render --scale 0.5: proxy plates at half the canvas (as oiiotool reads them), saying so in the
// header; --skip-existing does not take them for the full-size render's plates.
TEST(RenderTool, ProxyPlatesAreHalfSizeAndNotKeptForFullSize) {
    const GrassSway g = grass_sway("proxy");
    ASSERT_TRUE(g.shot);
    const fs::path& dir = g.dir;
    const std::string &shot_path = g.shot_path, &motion = g.motion;
    const std::string out = (dir / "grass.####.exr").string();
    const std::string frames = " --frames " + std::to_string(g.shot->start_frame) + "-" + std::to_string(g.shot->start_frame + 1);
    ASSERT_EQ(run_tool("render " + shot_path + " --motion " + motion + frames + " -o " + out + " --scale 0.5"), 0);
    const std::string plate = expand_frame_pattern(out, g.shot->start_frame);
    int status = -1;
    const std::string text = tool_output("oiiotool --info -v " + plate, status);
    ASSERT_EQ(status, 0) << text;
    EXPECT_NE(text.find("640 x  360"), std::string::npos) << text;
    EXPECT_NE(text.find("dyntex:scale: 0.5"), std::string::npos) << text;
    const Plate p = read_plate(plate);
    EXPECT_EQ(p.rgba.width, 640);
    EXPECT_EQ(p.fwd.size(), 640u * 360u * 2u);
    const auto proxy_time = fs::last_write_time(plate);
    // The full-size render renders the frames again, and its plates are full size.
    ASSERT_EQ(run_tool("render " + shot_path + " --motion " + motion + frames + " -o " + out + " --skip-existing"), 0);
    EXPECT_NE(fs::last_write_time(plate), proxy_time);
    EXPECT_EQ(read_plate(plate).rgba.width, 1280);
    EXPECT_NE(run_tool("render " + shot_path + " --motion " + motion + frames + " -o " + out + " --scale 0"), 0);
    fs::remove_all(dir);
}

// --skip-existing keeps only this render's plates: after the motion changes (a re-bake), a
// resumed render makes every plate again, with the new motion, and says so; run once more with
// the same motion, it keeps them all.
TEST(RenderTool, SkipExistingRendersAnotherMotionsPlatesAgain) {
    const fs::path dir = temp_dir("rekey");
    const std::string shot_path = kExamples + "/grass/grass.shot.json";
    Result<ShotData> shot = load_shot(shot_path);
    ASSERT_TRUE(shot) << shot.error().to_string();
    const fs::path a = dir / "a", b = dir / "b";
    fs::create_directories(a);
    fs::create_directories(b);
    const std::string old_motion = write_sway_motion(shot.value(), a, 0.05);
    const std::string new_motion = write_sway_motion(shot.value(), b, 0.08);
    const std::string frames = " --frames " + std::to_string(shot->start_frame) + "-" + std::to_string(shot->start_frame + 1);
    const std::string out = (dir / "p.####.exr").string(), fresh = (dir / "fresh" / "p.####.exr").string();
    ASSERT_EQ(run_tool("render " + shot_path + " --motion " + old_motion + frames + " -o " + out), 0);
    ASSERT_EQ(run_tool("render " + shot_path + " --motion " + new_motion + frames + " -o " + fresh), 0);
    int status = 0;
    const std::string said = render_output(shot_path, new_motion, frames + " -o " + out + " --skip-existing", status);
    ASSERT_EQ(status, 0) << said;
    EXPECT_NE(said.find("2 plates were made from other inputs or options"), std::string::npos) << said;
    for (int f = shot->start_frame; f <= shot->start_frame + 1; ++f) {
        const Plate got = read_plate(expand_frame_pattern(out, f)), want = read_plate(expand_frame_pattern(fresh, f));
        EXPECT_EQ(got.rgba.pixels, want.rgba.pixels) << "frame " << f << " kept the old motion's picture";
    }
    const std::string again = render_output(shot_path, new_motion, frames + " -o " + out + " --skip-existing", status);
    ASSERT_EQ(status, 0) << again;
    EXPECT_NE(again.find("2 complete plates kept"), std::string::npos) << again;
    EXPECT_EQ(again.find("other inputs"), std::string::npos) << again;
    fs::remove_all(dir);
}

// A shot whose loop was edited after the bake: render says the plates follow the motion's loop
// (one loop of the motion's frames), and renders them; a motion of the shot's loop says nothing.
TEST(RenderTool, AMotionOfAnotherLoopIsNoted) {
    const fs::path dir = temp_dir("loopnote");
    const std::string shot_path = example_shot_variant("grass", dir, [](nlohmann::json& d) { d["loop"]["period"] = 4; });
    Result<ShotData> shot = load_shot(shot_path);
    ASSERT_TRUE(shot) << shot.error().to_string();
    ShotData longer = shot.value();
    longer.period = 5;
    const std::string motion = write_sway_motion(longer, dir, 0.05);
    int status = 0;
    const std::string said = render_output(shot_path, motion, "--frames 1001 -o " + (dir / "p.####.exr").string(), status);
    ASSERT_EQ(status, 0) << said;
    EXPECT_NE(said.find("the motion loops in 5 s, the shot's 4 s: it follows the motion"), std::string::npos) << said;
    const std::string fits = write_sway_motion(shot.value(), dir, 0.05);
    const std::string quiet = render_output(shot_path, fits, "--frames 1001 -o " + (dir / "q.####.exr").string(), status);
    ASSERT_EQ(status, 0) << quiet;
    EXPECT_EQ(quiet.find("loops in"), std::string::npos) << quiet;
    fs::remove_all(dir);
}

// A loop that is not a whole number of frames (4.01 s at 24 fps: 96.24) is played in 96 frames
// of 4.01/96 s each, as the exports key it, so frame first + 96 equals frame first (it was at
// k / fps, and the loop jumped at its wrap); the render says so.
TEST(RenderTool, ALoopOfAFractionalFrameCountStillCloses) {
    const fs::path dir = temp_dir("fractional");
    const std::string shot_path = example_shot_variant("grass", dir, [](nlohmann::json& d) { d["loop"]["period"] = 4.01; });
    Result<ShotData> shot = load_shot(shot_path);
    ASSERT_TRUE(shot) << shot.error().to_string();
    const std::string motion = write_sway_motion(shot.value(), dir, 0.05);
    const std::string out = (dir / "p.####.exr").string();
    int status = 0;
    const std::string said = render_output(shot_path, motion, "--frames 1001,1097,1002 -o " + out, status);
    ASSERT_EQ(status, 0) << said;
    EXPECT_NE(said.find("note: the loop of 4.01 s is 96.24 frames at 24 fps: it is played in 96 frames"), std::string::npos)
        << said;
    const Plate first = read_plate(expand_frame_pattern(out, 1001)), again = read_plate(expand_frame_pattern(out, 1097));
    const Plate next = read_plate(expand_frame_pattern(out, 1002));
    EXPECT_EQ(first.rgba.pixels, again.rgba.pixels);
    EXPECT_EQ(first.fwd, again.fwd);
    EXPECT_NE(first.rgba.pixels, next.rgba.pixels);  // and the loop does move
    fs::remove_all(dir);
}

// A walk does not loop, and its end pose falls between two frames: its plates run to the first
// frame at or after the end, which shows the end pose (the same picture as any frame after it),
// and its glTF and USD are keyed at the same frames, 1/24 s apart (they were spread over the
// duration, and the plates stopped a frame short of the end pose).
TEST(RenderTool, AWalksLastPlateIsItsEndPose) {
    const fs::path dir = temp_dir("walk_end");
    const std::string shot = kExamples + "/person/person_walk.shot.json";
    const std::string motion = (dir / "w.motion.json").string();
    ASSERT_EQ(run_tool("bake " + shot + " -o " + motion), 0);
    const double duration = nlohmann::json::parse(std::ifstream(motion))["period"].get<double>();
    const long K = static_cast<long>(std::ceil(duration * 24 - 1e-9));
    ASSERT_GT(K, 24);
    int status = 0;
    std::string said = render_output(shot, motion, "--dry-run -o " + (dir / "p.####.exr").string(), status);
    ASSERT_EQ(status, 0) << said;
    EXPECT_NE(said.find("would render " + std::to_string(K + 1) + " frames of " + std::to_string(K + 1)), std::string::npos) << said;
    const std::string out = (dir / "p.####.exr").string();
    const int last = 1001 + static_cast<int>(K);
    said = render_output(shot, motion, "--single-part --frames " + std::to_string(last - 1) + "," + std::to_string(last) + ",5000 -o " + out, status);
    ASSERT_EQ(status, 0) << said;
    EXPECT_NE(said.find("1 frame lies outside the walk (frames 1001 to " + std::to_string(last) + ","), std::string::npos) << said;
    const Plate before = read_plate(expand_frame_pattern(out, last - 1)), end = read_plate(expand_frame_pattern(out, last)),
                after = read_plate(expand_frame_pattern(out, 5000));
    EXPECT_EQ(end.rgba.pixels, after.rgba.pixels);  // the end pose, held
    EXPECT_NE(before.rgba.pixels, end.rgba.pixels);  // still walking a frame before

    ASSERT_EQ(run_tool("export " + shot + " --motion " + motion + " -o " + (dir / "w.gltf").string()), 0);
    const auto gltf = nlohmann::json::parse(std::ifstream(dir / "w.gltf"));
    const auto& input = gltf["accessors"][gltf["animations"][0]["samplers"][0]["input"].get<std::size_t>()];
    EXPECT_EQ(input["count"].get<long>(), K + 1);
    EXPECT_NEAR(input["max"][0].get<double>(), K / 24.0, 1e-6);
    ASSERT_EQ(run_tool("export " + shot + " --motion " + motion + " -o " + (dir / "w.usda").string()), 0);
    std::ifstream usda(dir / "w.usda");
    const std::string text((std::istreambuf_iterator<char>(usda)), {});
    EXPECT_NE(text.find("endTimeCode = " + std::to_string(last) + "\n"), std::string::npos);
    EXPECT_NE(text.find("timeCodesPerSecond = 24\n"), std::string::npos);
    fs::remove_all(dir);
}

// The preview GIF of the whole loop is <plate name>.gif; one of part of it (a farm chunk) is named
// by its range, so chunks neither overwrite one another's nor the loop's (the last chunk won).
TEST(RenderTool, APreviewGifOfPartOfTheLoopIsNamedByItsRange) {
    const fs::path dir = temp_dir("gifrange");
    const std::string shot_path = example_shot_variant("grass", dir, [](nlohmann::json& d) { d["loop"]["period"] = 0.25; });
    const std::string out = (dir / "p" / "grass.####.exr").string();
    const std::string base = "render " + shot_path + " --rest --single-part --preview-gif -o " + out;
    ASSERT_EQ(run_tool(base), 0);  // the whole loop: 6 frames from 1001
    const fs::path whole = dir / "p" / "preview" / "grass.gif";
    ASSERT_TRUE(fs::exists(whole));
    const auto written = fs::last_write_time(whole);
    ASSERT_EQ(run_tool(base + " --frames 1001-1003"), 0);
    ASSERT_EQ(run_tool(base + " --frames 1004-1005"), 0);
    EXPECT_TRUE(fs::exists(dir / "p" / "preview" / "grass.1001-1003.gif"));
    EXPECT_TRUE(fs::exists(dir / "p" / "preview" / "grass.1004-1005.gif"));
    EXPECT_EQ(fs::last_write_time(whole), written);
    fs::remove_all(dir);
}
