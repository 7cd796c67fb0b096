// `dyntex render` end to end on the bundled examples: rest identity, seamless loop, motion
// vectors on bamboo, and an interrupted render resumed with --skip-existing.
#include <gtest/gtest.h>

#include <OpenImageIO/imageio.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <complex>
#include <filesystem>
#include <fstream>
#include <map>
#include <thread>

#include "dyntex/formats/colour.hpp"
#include "dyntex/formats/layer_stack_io.hpp"
#include "dyntex/formats/motion_json.hpp"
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

}  // namespace

TEST(RenderTool, RestReproducesEveryExampleComposite) {
    const fs::path dir = temp_dir("rest");
    for (const char* name : {"grass", "bamboo", "person"}) {
        const std::string shot_path = kExamples + "/" + name + "/" + name + ".shot.json";
        const std::string out = (dir / (std::string(name) + ".####.exr")).string();
        ASSERT_EQ(run_tool("render " + shot_path + " --rest --frames 1001 --float --single-part -o " + out), 0) << name;
        Result<ShotData> shot = load_shot(shot_path);
        ASSERT_TRUE(shot) << shot.error().to_string();
        Result<ColourConfig> cc = ColourConfig::load(shot->ocio_config);
        ASSERT_TRUE(cc);
        Result<LayerStack> stack = load_layer_stack(shot.value(), cc.value());
        ASSERT_TRUE(stack) << stack.error().to_string();
        // The input composite: its layers "over" in linear light, converted to the output space.
        ImageRGBA ref = render::composite_layers(stack.value());
        ASSERT_TRUE(cc->convert(ref, stack->working_space, shot->output_space));
        const Plate plate = read_plate(expand_frame_pattern(out, 1001));
        ASSERT_EQ(plate.rgba.pixels.size(), ref.pixels.size());
        std::vector<unsigned char> a, b;
        ASSERT_TRUE(cc->to_display_rgba8(plate.rgba, shot->output_space, shot->display, shot->view, a));
        ASSERT_TRUE(cc->to_display_rgba8(ref, shot->output_space, shot->display, shot->view, b));
        int worst = 0;
        for (std::size_t i = 0; i < a.size(); ++i) worst = std::max(worst, std::abs(int(a[i]) - int(b[i])));
        EXPECT_LE(worst, 1) << name << ": display code values differ by " << worst;
    }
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
            const int x0 = std::clamp(static_cast<int>(std::floor(px)), 0, W - 2), y0 = std::clamp(static_cast<int>(std::floor(py)), 0, H - 2);
            const double ax = std::clamp(px - x0, 0.0, 1.0), ay = std::clamp(py - y0, 0.0, 1.0);
            for (int c = 0; c < 4; ++c) {
                auto at = [&](int xx, int yy) { return double(f0.rgba.at(xx, yy)[c]); };
                const double pred = (1 - ay) * ((1 - ax) * at(x0, y0) + ax * at(x0 + 1, y0)) +
                                    ay * ((1 - ax) * at(x0, y0 + 1) + ax * at(x0 + 1, y0 + 1));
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
    // The figure: at least twice as well (RMS) as the frame itself. The composite's
    // vectors are those of the moving layers (see renderer.hpp), so the leaves' anti-aliased
    // edges move with them; measured ~0.29.
    EXPECT_LT(warped, 0.5 * still) << "still " << still << " warped " << warped << " moving " << moving
                                   << " occluded " << occluded;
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

TEST(RenderTool, BadArgumentsAreUsageErrors) {
    const std::string shot_path = kExamples + "/grass/grass.shot.json";
    EXPECT_EQ(run_tool("render " + shot_path + " --rest --frames 10-5"), 2);
    EXPECT_EQ(run_tool("render " + shot_path + " --rest --compression lzw"), 2);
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
    for (int f = shot->start_frame; f <= shot->start_frame + 2; ++f) {
        const std::string name = expand_frame_pattern("g.####.exr", f);
        const std::string a = bytes(dir / "1" / name), b = bytes(dir / "2" / name);
        EXPECT_FALSE(a.empty());
        EXPECT_TRUE(a == b) << name;
    }
    fs::remove_all(dir);
}
