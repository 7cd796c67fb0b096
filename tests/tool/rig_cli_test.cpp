// The rig room on the bundled examples and through the command line: every opaque pixel of every
// rigged layer has a bone, the card meshes reproduce each layer at rest, the person's rectangles
// hold its body parts; `dyntex rig` reports per layer, `dyntex init` makes a shot that loads, and
// refuses what is not a painting without writing anything.
#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <set>
#include <sys/wait.h>

#include <OpenImageIO/imageio.h>
#include <tiny_gltf.h>
#include <nlohmann/json.hpp>

#include "../rig/rig_test_util.hpp"
#include "dyntex/formats/colour.hpp"
#include "dyntex/formats/layer_stack_io.hpp"
#include "dyntex/formats/psd_writer.hpp"
#include "dyntex/formats/shot_json.hpp"
#include "dyntex/plant/branches.hpp"
#include "dyntex/rig/regions.hpp"

namespace fs = std::filesystem;
using namespace dyntex;

namespace {

const fs::path kExamples = fs::path(DYNTEX_SOURCE_DIR) / "pipeline_examples";

/// An opaque white w x h layer at (x, y): a stem the automatic rig skeletonises.
PsdLayer white_layer(const std::string& name, int x, int y, int w, int h) {
    PsdLayer l;
    l.name = name;
    l.x = x, l.y = y, l.width = w, l.height = h;
    l.rgba.assign(static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 4, 255);
    return l;
}

struct ToolRun {
    int status = -1;
    std::string out;  // stdout only
    std::string all;  // stdout then stderr
};

/// A shell command's stdout, and its exit status in `status` (-1 when it did not exit).
std::string command_output(const std::string& cmd, int& status) {
    std::string out;
    FILE* pipe = popen(cmd.c_str(), "r");
    std::array<char, 4096> buf{};
    while (std::size_t n = std::fread(buf.data(), 1, buf.size(), pipe)) out.append(buf.data(), n);
    const int raw = pclose(pipe);
    status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
    return out;
}

/// Runs the tool in `cwd`; stdout and stderr are kept apart (the JSON report is stdout alone).
ToolRun run(const std::string& args, const fs::path& cwd) {
    const fs::path err = cwd / ".stderr";
    const std::string cmd = "cd '" + cwd.string() + "' && '" + std::string(DYNTEX_TOOL) + "' " + args + " 2>'" + err.string() + "'";
    ToolRun r;
    r.out = command_output(cmd, r.status);
    std::ifstream e(err);
    r.all = r.out + std::string(std::istreambuf_iterator<char>(e), {});
    fs::remove(err);
    return r;
}

/// A fresh scratch folder per test (named after it), removed afterwards.
class RigCli : public ::testing::Test {
protected:
    // The pid too: two checkouts' test runs on one machine must not share a folder.
    const fs::path dir = fs::temp_directory_path() / ("dyntex_rigcli_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) +
                                                      "_" + std::to_string(::getpid()));
    void SetUp() override { fs::remove_all(dir), fs::create_directories(dir); }
    void TearDown() override { fs::remove_all(dir); }
    /// Files below dir (to show that a refused command wrote nothing).
    [[nodiscard]] std::size_t file_count() const {
        return static_cast<std::size_t>(std::distance(fs::recursive_directory_iterator(dir), fs::recursive_directory_iterator()));
    }
};

struct Example {
    ShotData shot;
    LayerStack stack;
};

Example load_example(const std::string& name) {
    Example ex;
    auto shot = load_shot((kExamples / name / (name + ".shot.json")).string());
    EXPECT_TRUE(shot) << shot.error().to_string();
    if (!shot) return ex;
    ex.shot = *shot;
    auto cc = ColourConfig::load(shot->ocio_config);
    EXPECT_TRUE(cc) << cc.error().to_string();
    if (!cc) return ex;
    auto st = load_layer_stack(*shot, *cc);
    EXPECT_TRUE(st) << st.error().to_string();
    if (st) ex.stack = std::move(*st);
    return ex;
}

}  // namespace

// Coverage 100 % of opaque pixels on every example, every opaque pixel labelled with a bone of its
// own layer (and no background pixel), and the rest-pose card meshes reproduce every layer.
TEST(RigExamples, FullCoverageAndExactRestCards) {
    for (const char* name : {"grass", "bamboo", "person"}) {
        SCOPED_TRACE(name);
        const Example ex = load_example(name);
        ASSERT_FALSE(ex.stack.layers.empty());
        const RigData& rig = ex.shot.rig;
        std::vector<LayerRegionReport> rep;
        auto maps = compute_regions(rig, ex.stack, RegionOptions{}, &rep);
        ASSERT_TRUE(maps) << maps.error().to_string();
        const std::vector<int> lm = match_layers(rig, ex.stack);
        int rigged = 0, bones = 0;
        for (std::size_t li = 0; li < ex.stack.layers.size(); ++li) {
            const Layer& L = ex.stack.layers[li];
            const RegionMap& m = (*maps)[li];
            SCOPED_TRACE(L.name);
            EXPECT_EQ(rep[li].layer, L.name);
            EXPECT_DOUBLE_EQ(rep[li].coverage, 1.0);
            EXPECT_EQ(rep[li].covered_pixels, rep[li].opaque_pixels);
            bones += rep[li].bones;
            if (rep[li].bones == 0) {
                EXPECT_EQ(L.name, "background");  // the examples rig every other layer
                continue;
            }
            ++rigged;
            EXPECT_GT(rep[li].opaque_pixels, 0);
            long opaque = 0, wrong = 0;
            for (int y = 0; y < L.image.height; ++y)
                for (int x = 0; x < L.image.width; ++x) {
                    const bool o = L.image.alpha(x, y) > 1.0f / 255;
                    const int b = m.at(x, y);
                    opaque += o ? 1 : 0;
                    if (o != (b >= 0) || (b >= 0 && lm[static_cast<std::size_t>(rig.bones[b].layer)] != static_cast<int>(li))) ++wrong;
                }
            EXPECT_EQ(opaque, rep[li].opaque_pixels);
            EXPECT_EQ(wrong, 0);
        }
        EXPECT_EQ(bones, static_cast<int>(rig.bones.size()));
        EXPECT_EQ(rigged + 1, static_cast<int>(ex.stack.layers.size()));
        auto cards = build_cards(rig, ex.stack, RegionOptions{}, *maps);
        ASSERT_TRUE(cards) << cards.error().to_string();
        EXPECT_EQ(cards->meshes.size(), ex.stack.layers.size());  // every example layer holds paint
        test::check_cards(*cards, ex.stack, rig);
    }
}

// Fig. 6b: the person's rectangles alone (before the nearest-bone fill) hold every opaque pixel of
// each body-part layer, and each part's pixels all belong to that part's bone.
TEST(RigExamples, PersonRectsCoverTheBodyParts) {
    const Example ex = load_example("person");
    ASSERT_FALSE(ex.stack.layers.empty());
    const RigData& rig = ex.shot.rig;
    std::vector<LayerRegionReport> rep;
    auto maps = compute_regions(rig, ex.stack, RegionOptions{}, &rep);
    ASSERT_TRUE(maps) << maps.error().to_string();
    int parts = 0;
    for (std::size_t li = 0; li < ex.stack.layers.size(); ++li) {
        const Layer& L = ex.stack.layers[li];
        if (L.name == "background") continue;
        SCOPED_TRACE(L.name);
        ++parts;
        ASSERT_EQ(rep[li].bones, 1);
        const RegionMap& m = (*maps)[li];
        ASSERT_EQ(m.regions.size(), 1u);
        EXPECT_EQ(rig.bones[m.regions[0].bone].name, L.name);
        for (std::size_t i = 0; i < m.bone.size(); ++i)
            if (m.bone[i] >= 0) {
                ASSERT_EQ(m.bone[i], m.regions[0].bone);
            }
        // Every part's rect holds all its pixels (the head's reaches down to the neck stub).
        EXPECT_EQ(rep[li].region_pixels, rep[li].opaque_pixels);
    }
    EXPECT_EQ(parts, 12);
}

// `dyntex rig SHOT`: a per-layer table (bones, branches, coverage, time) and, with --json, the
// same as data; bones add up to the rig's, coverage is 100 %.
TEST_F(RigCli, RigReportsEveryLayer) {
    const std::string shot = (kExamples / "bamboo" / "bamboo.shot.json").string();
    const ToolRun text = run("rig '" + shot + "'", dir);
    ASSERT_EQ(text.status, 0) << text.all;
    for (const char* col : {"layer", "bones", "branches", "coverage", "regions", "time_ms"}) EXPECT_NE(text.out.find(col), std::string::npos) << col;
    for (const char* layer : {"background", "culm", "branch", "leaf"}) EXPECT_NE(text.out.find(layer), std::string::npos) << layer;

    const ToolRun js = run("rig '" + shot + "' --json", dir);
    ASSERT_EQ(js.status, 0) << js.all;
    const auto j = nlohmann::json::parse(js.out);
    auto rig = load_rig((kExamples / "bamboo" / "bamboo.rig.json").string());
    ASSERT_TRUE(rig) << rig.error().to_string();
    EXPECT_EQ(j.at("bones").get<std::size_t>(), rig->bones.size());
    ASSERT_EQ(j.at("layers").size(), 10u);  // background, culm, branch_1, branch_2, leaf_1 .. leaf_6
    int bones = 0;
    for (const auto& l : j.at("layers")) {
        bones += l.at("bones").get<int>();
        EXPECT_DOUBLE_EQ(l.at("coverage").get<double>(), 1.0) << l.dump();
        EXPECT_GE(l.at("seconds").get<double>(), 0.0);
        EXPECT_GE(l.at("branches").get<int>(), l.at("bones").get<int>() > 0 ? 1 : 0);
        EXPECT_EQ(l.at("covered_pixels"), l.at("opaque_pixels"));
    }
    EXPECT_EQ(bones, static_cast<int>(rig->bones.size()));
    EXPECT_EQ(file_count(), 0u);  // no -o: nothing written
    // The bundled bamboo keeps crossing parts on separate layers: nothing to warn about.
    for (const auto& l : j.at("layers"))
        EXPECT_LE(l.at("crossing_pixels").get<long>() * 200, l.at("opaque_pixels").get<long>()) << l.dump();
    EXPECT_EQ(js.all.find("tear apart"), std::string::npos) << js.all;
}

// Two unrelated strokes crossing in an X on one layer: `dyntex rig` says they will tear and what
// to do; drawn on two layers, it says nothing.
TEST_F(RigCli, RigWarnsOfPartsCrossingInOneLayer) {
    const int W = 120;
    auto stick = [](int x, int y, bool rising) { return std::abs((rising ? (W - 1 - x) : x) - y) <= 4; };
    auto write_png = [&](const std::string& name, bool a, bool b) {
        std::vector<unsigned char> px(static_cast<std::size_t>(W) * W * 4, 0);
        for (int y = 0; y < W; ++y)
            for (int x = 0; x < W; ++x)
                if ((a && stick(x, y, true)) || (b && stick(x, y, false))) {
                    unsigned char* q = &px[(static_cast<std::size_t>(y) * W + x) * 4];
                    q[0] = 60, q[1] = 140, q[2] = 40, q[3] = 255;
                }
        auto out = OIIO::ImageOutput::create((dir / name).string());
        ASSERT_TRUE(out && out->open((dir / name).string(), OIIO::ImageSpec(W, W, 4, OIIO::TypeDesc::UINT8)));
        ASSERT_TRUE(out->write_image(OIIO::TypeDesc::UINT8, px.data()));
        out->close();
    };
    write_png("x.png", true, true);
    write_png("a.png", true, false);
    write_png("b.png", false, true);
    std::ofstream(dir / "one.json") << R"({"canvas": [120, 120], "layers": [{"name": "leaf", "file": "x.png"}]})";
    std::ofstream(dir / "two.json") << R"({"canvas": [120, 120], "layers": [{"name": "leaf", "file": "a.png"}, {"name": "leaf_2", "file": "b.png"}]})";
    auto shot = [&](const std::string& name, const std::string& manifest, const std::string& layer_b) {
        std::ofstream(dir / name) << R"({"layers": {"manifest": ")" + manifest + R"("}, "rig": {"nodes": [
            {"pos": [6, 114], "fixed": true}, {"pos": [114, 6]}, {"pos": [6, 6], "fixed": true}, {"pos": [114, 114]}],
            "bones": [{"from": 0, "to": 1, "layer": "leaf"}, {"from": 2, "to": 3, "layer": ")" + layer_b + R"("}]}})";
    };
    shot("one.shot.json", "one.json", "leaf");
    shot("two.shot.json", "two.json", "leaf_2");
    const ToolRun one = run("rig one.shot.json", dir);
    ASSERT_EQ(one.status, 0) << one.all;
    EXPECT_NE(one.all.find("note: layer 'leaf': parts that share no joint cross over"), std::string::npos) << one.all;
    EXPECT_NE(one.all.find("put overlapping parts on separate layers"), std::string::npos) << one.all;
    const ToolRun two = run("rig two.shot.json --json", dir);
    ASSERT_EQ(two.status, 0) << two.all;
    EXPECT_EQ(two.all.find("tear apart"), std::string::npos) << two.all;
    // (Held in a variable: a range-for over a member of a temporary reads it after it is freed.)
    const nlohmann::json report = nlohmann::json::parse(two.out);
    for (const auto& l : report.at("layers")) EXPECT_EQ(l.at("crossing_pixels"), 0) << l.dump();
}

// `dyntex rig SHOT --regions-png DIR`: one picture per rigged layer, read back with OpenImageIO:
// opaque exactly where the region map has a bone, one colour per bone (the same for all its
// region pixels, 3/5 of it where the nearest-bone fill gave the pixel), different bones told
// apart.
TEST_F(RigCli, RegionsPngShowsEveryBoneInItsOwnColour) {
    const Example ex = load_example("grass");
    auto maps = compute_regions(ex.shot.rig, ex.stack, RegionOptions{});
    ASSERT_TRUE(maps) << maps.error().to_string();
    const ToolRun r = run("rig '" + (kExamples / "grass" / "grass.shot.json").string() + "' --regions-png pics", dir);
    ASSERT_EQ(r.status, 0) << r.all;
    int pictures = 0;
    for (const RegionMap& m : *maps) {
        const std::string name = ex.stack.layers[static_cast<std::size_t>(m.layer)].name;
        const fs::path png = dir / "pics" / (name + ".regions.png");
        if (m.bone.empty()) {
            EXPECT_FALSE(fs::exists(png)) << name;
            continue;
        }
        SCOPED_TRACE(name);
        ++pictures;
        auto in = OIIO::ImageInput::open(png.string());
        ASSERT_TRUE(in) << png;
        ASSERT_EQ(in->spec().width, m.width);
        ASSERT_EQ(in->spec().height, m.height);
        ASSERT_EQ(in->spec().nchannels, 4);
        std::vector<unsigned char> px(static_cast<std::size_t>(m.width) * m.height * 4);
        ASSERT_TRUE(in->read_image(0, 0, 0, 4, OIIO::TypeDesc::UINT8, px.data()));
        std::map<int, std::array<unsigned char, 3>> colour;  // per bone, from its region pixels
        long wrong = 0;
        for (std::size_t i = 0; i < m.bone.size(); ++i) {
            const unsigned char* p = &px[4 * i];
            if ((p[3] == 255) != (m.bone[i] >= 0)) ++wrong;
            if (m.bone[i] < 0 || !m.in_region[i]) continue;
            const auto [it, fresh] = colour.insert({m.bone[i], {p[0], p[1], p[2]}});
            if (!fresh && (it->second[0] != p[0] || it->second[1] != p[1] || it->second[2] != p[2])) ++wrong;
        }
        for (std::size_t i = 0; i < m.bone.size(); ++i) {
            if (m.bone[i] < 0 || m.in_region[i] || !colour.count(m.bone[i])) continue;
            const auto& c = colour[m.bone[i]];
            for (int k = 0; k < 3; ++k)
                if (px[4 * i + k] != c[k] * 3 / 5) ++wrong;
        }
        EXPECT_EQ(wrong, 0);
        std::set<std::array<unsigned char, 3>> distinct;
        for (const auto& [bone, c] : colour) distinct.insert(c);
        EXPECT_EQ(distinct.size(), colour.size());  // no two bones of a layer share a colour
    }
    EXPECT_GT(pictures, 0);
}

// `dyntex rig SHOT --auto -o X.rig.json`: an automatic rig that loads, on the painted layers only.
TEST_F(RigCli, AutoRigWritesALoadableRig) {
    const std::string shot = (kExamples / "bamboo" / "bamboo.shot.json").string();
    const ToolRun r = run("rig '" + shot + "' --auto --json -o auto.rig.json", dir);
    ASSERT_EQ(r.status, 0) << r.all;
    auto rig = load_rig((dir / "auto.rig.json").string());
    ASSERT_TRUE(rig) << rig.error().to_string();
    EXPECT_GT(rig->bones.size(), 100u);
    const std::set<std::string> names(rig->layer_names.begin(), rig->layer_names.end());
    EXPECT_EQ(names.count("background"), 0u);
    const auto j = nlohmann::json::parse(r.out);
    for (const auto& l : j.at("layers")) {
        EXPECT_DOUBLE_EQ(l.at("coverage").get<double>(), 1.0) << l.dump();
        if (l.at("layer") == "background") {
            EXPECT_TRUE(l.contains("skipped_because"));
        }
    }
}

// `dyntex init PAINTING.psd`: a shot and rig beside it that `dyntex inspect` loads; the background
// layer is skipped with its reason.
TEST_F(RigCli, InitMakesAShotInspectLoads) {
    const std::string psd = (kExamples / "grass" / "grass.psd").string();
    const ToolRun r = run("init '" + psd + "' -o g.shot.json", dir);
    ASSERT_EQ(r.status, 0) << r.all;
    EXPECT_TRUE(fs::exists(dir / "g.shot.json"));
    EXPECT_TRUE(fs::exists(dir / "g.rig.json"));
    EXPECT_NE(r.all.find("'background': skipped"), std::string::npos) << r.all;
    const ToolRun ins = run("inspect g.shot.json", dir);
    EXPECT_EQ(ins.status, 0) << ins.all;
    EXPECT_NE(ins.all.find("grass_front"), std::string::npos) << ins.all;
    auto shot = load_shot((dir / "g.shot.json").string());
    ASSERT_TRUE(shot) << shot.error().to_string();
    EXPECT_GT(shot->rig.bones.size(), 10u);
    // Defaults: the picture about 2 m tall, a 10 s loop at 24 fps from 1001.
    EXPECT_DOUBLE_EQ(shot->pixels_per_metre, 720.0 / 2);
    EXPECT_EQ(shot->period, 10);
    EXPECT_EQ(shot->fps, 24);
    EXPECT_EQ(shot->start_frame, 1001);
    // What a show sets: the scale from the picture's height, the loop, the frame rate, the start.
    ASSERT_EQ(run("init '" + psd + "' -o h.shot.json --height-m 1.5 --period 6 --fps 25 --start-frame 101", dir).status, 0);
    auto show = load_shot((dir / "h.shot.json").string());
    ASSERT_TRUE(show) << show.error().to_string();
    EXPECT_DOUBLE_EQ(show->pixels_per_metre, 720.0 / 1.5);
    EXPECT_EQ(show->period, 6);
    EXPECT_EQ(show->fps, 25);
    EXPECT_EQ(show->start_frame, 101);
    EXPECT_EQ(run("init '" + psd + "' -o z.shot.json --fps 0", dir).status, 2);
    EXPECT_EQ(run("init '" + psd + "' -o z.shot.json --height-m 1e-9", dir).status, 2);
    // NaN slipped past CLI11's range checks into the shot (a schema error on the written file);
    // values past the schema's bounds are the option's usage error too.
    for (const char* opt : {"--wind nan", "--period nan", "--fps inf", "--bone-length nan", "--period 1e300", "--wind 101"}) {
        const auto bad = run("init '" + psd + "' -o z.shot.json " + opt, dir);
        EXPECT_EQ(bad.status, 2) << opt << ": " << bad.all;
        EXPECT_NE(bad.all.find("is not a number"), std::string::npos) << bad.all;
    }
    EXPECT_FALSE(fs::exists(dir / "z.shot.json"));
    // The shot is named from its file: made a name when the file's is not one (a space), and a
    // file name that gives none is a usage error before any rig is made.
    const ToolRun spaced = run("init '" + psd + "' -o 'my shot.shot.json'", dir);
    ASSERT_EQ(spaced.status, 0) << spaced.all;
    EXPECT_NE(spaced.all.find("shot name 'my_shot' (from the file name 'my shot'"), std::string::npos) << spaced.all;
    auto spaced_shot = load_shot((dir / "my shot.shot.json").string());
    ASSERT_TRUE(spaced_shot) << spaced_shot.error().to_string();
    EXPECT_EQ(spaced_shot->name, "my_shot");
    EXPECT_TRUE(fs::exists(dir / "my shot.rig.json"));
    const ToolRun nameless = run("init '" + psd + "' -o .shot.json", dir);
    EXPECT_EQ(nameless.status, 2) << nameless.all;
    EXPECT_NE(nameless.all.find("-o .shot.json: its file name gives the shot no name"), std::string::npos) << nameless.all;
    EXPECT_EQ(nameless.all.find("bones"), std::string::npos) << nameless.all;  // refused before the rig
    EXPECT_FALSE(fs::exists(dir / ".shot.json"));
}

// The shortest path, painting -> init -> bake, on the bundled bamboo: the automatic rig puts
// every layer's branches (long and short) in one group, and its default representative (the
// longest branch) keeps every branch within the linear beam's range, so the bake meets its error
// bound and says nothing about swaying. The same rig with a short representative named in a
// group sways its long branches past that range, which the bake notes (and the motion file's
// info lists). Before, the median branch was the default and 1888 of 2802 bones swung by more
// than a radian; the Fourier bound was missed by 30x.
TEST_F(RigCli, InitThenBakeSwaysWithinTheLinearRange) {
    const std::string psd = (kExamples / "bamboo" / "bamboo.psd").string();
    ASSERT_EQ(run("init '" + psd + "' -o b.shot.json", dir).status, 0);
    const ToolRun bake = run("bake b.shot.json -o b.motion.json", dir);
    ASSERT_EQ(bake.status, 0) << bake.all;
    EXPECT_EQ(bake.all.find("sway beyond"), std::string::npos) << bake.all;
    auto motion = nlohmann::json::parse(std::ifstream(dir / "b.motion.json"));
    EXPECT_LE(motion.at("error_px").get<double>(), 0.05) << bake.all;
    EXPECT_TRUE(motion.at("info").at("over_sway").empty());
    // A short representative: the first branch under 30 px (a leaf's side spur) for its group.
    auto rig = nlohmann::json::parse(std::ifstream(dir / "b.rig.json"));
    auto shot = load_shot((dir / "b.shot.json").string());
    ASSERT_TRUE(shot) << shot.error().to_string();
    RigData r = shot->rig;
    ASSERT_TRUE(build_topology(r).empty());
    const auto branches = extract_branches(r);
    int group = -1, bone = -1;
    for (const Branch& b : branches)
        if (b.length_px < 30 && b.bones.size() >= 1) { group = b.group, bone = b.bones.front(); break; }
    ASSERT_GE(bone, 0);
    const std::string gname = r.groups[static_cast<std::size_t>(group)].name;
    for (auto& g : rig.at("groups"))
        if (g.at("name") == gname) g["representative"] = r.bones[static_cast<std::size_t>(bone)].name;
    // init names each group's representative in the rig file, the longest branch (the default),
    // and inspect shows it; then a short one named instead.
    for (const auto& gj : rig.at("groups")) EXPECT_TRUE(gj.contains("representative")) << gj.dump();
    auto reps = [&] {
        std::map<std::string, nlohmann::json> out;
        const auto doc = nlohmann::json::parse(run("inspect --json b.shot.json", dir).out);  // kept: the loop reads into it
        for (const auto& gj : doc.at("groups")) out[gj.at("name").get<std::string>()] = gj.at("representative");
        return out;
    };
    const auto before = reps();
    double longest = 0;
    for (const Branch& b : branches)
        if (b.group == group) longest = std::max(longest, b.length_px);
    EXPECT_EQ(before.at(gname).at("chosen"), "by the rig");
    EXPECT_DOUBLE_EQ(before.at(gname).at("length_px").get<double>(), longest);
    std::ofstream(dir / "b.rig.json") << rig.dump();
    const auto after = reps();
    EXPECT_EQ(after.at(gname).at("chosen"), "by the rig");
    EXPECT_EQ(after.at(gname).at("first_bone"), r.bones[static_cast<std::size_t>(bone)].name);
    EXPECT_LT(after.at(gname).at("length_px").get<double>(), 30);
    const ToolRun short_rep = run("bake b.shot.json -o s.motion.json", dir);
    ASSERT_EQ(short_rep.status, 0) << short_rep.all;
    EXPECT_NE(short_rep.all.find("note: group '" + gname + "': "), std::string::npos) << short_rep.all;
    EXPECT_NE(short_rep.all.find("sway beyond the linear beam's range"), std::string::npos) << short_rep.all;
    motion = nlohmann::json::parse(std::ifstream(dir / "s.motion.json"));
    ASSERT_FALSE(motion.at("info").at("over_sway").empty());
    EXPECT_EQ(motion.at("info").at("over_sway")[0].at("group"), gname);
    EXPECT_GT(motion.at("info").at("over_sway")[0].at("worst_tip_sway").get<double>(), 0.5);
    // No representative named: the default, the longest, which inspect says.
    for (auto& gj : rig.at("groups"))
        if (gj.at("name") == gname) gj.erase("representative");
    std::ofstream(dir / "b.rig.json") << rig.dump();
    const auto unnamed = reps();
    EXPECT_EQ(unnamed.at(gname).at("chosen"), "the longest branch");
    EXPECT_DOUBLE_EQ(unnamed.at(gname).at("length_px").get<double>(), longest);
    // A bound the compression cannot meet is said, not only printed beside the error.
    EXPECT_EQ(bake.all.find("misses its error bound"), std::string::npos) << bake.all;
    const ToolRun tight = run("bake b.shot.json --error-px 1e-12 -o t.motion.json", dir);
    ASSERT_EQ(tight.status, 0) << tight.all;
    EXPECT_NE(tight.all.find("note: the baked motion misses its error bound"), std::string::npos) << tight.all;
}

// A painting whose shading is a clipping mask: `init` rigs the stem and not the shade (which
// moves with the stem), and `inspect` says so.
TEST_F(RigCli, InitRigsAClippingMaskWithItsBase) {
    PsdDocument doc;
    doc.width = 64;
    doc.height = 160;
    const PsdLayer stem = white_layer("stem", 28, 10, 8, 140);
    PsdLayer shade;
    shade.name = "shade";
    shade.width = doc.width, shade.height = doc.height;
    for (int i = 0; i < doc.width * doc.height; ++i) shade.rgba.insert(shade.rgba.end(), {40, 20, 90, 255});
    shade.clipped = true;
    doc.layers = {stem, shade};
    ASSERT_TRUE(write_psd((dir / "clip.psd").string(), doc));
    const ToolRun r = run("init clip.psd -o c.shot.json", dir);
    ASSERT_EQ(r.status, 0) << r.all;
    EXPECT_NE(r.all.find("layer 'shade': skipped: clipped to 'stem': moves with it"), std::string::npos) << r.all;
    const ToolRun ins = run("inspect --json c.shot.json", dir);
    ASSERT_EQ(ins.status, 0) << ins.all;
    const auto j = nlohmann::json::parse(ins.out);
    const auto& layers = j.at("layers");
    ASSERT_EQ(layers.size(), 2u);
    EXPECT_GT(layers[0].at("bones").get<int>(), 0);
    EXPECT_NE(r.all.find("c.rig.json (" + std::to_string(layers[0].at("bones").get<int>()) + " bones)"), std::string::npos)
        << r.all;
    // A short blade is one bone, and the closing line says so in the singular (it said "(1 bones)").
    PsdDocument blade_doc;
    blade_doc.width = 64;
    blade_doc.height = 48;
    blade_doc.layers = {white_layer("blade", 28, 10, 10, 30)};
    ASSERT_TRUE(write_psd((dir / "blade.psd").string(), blade_doc));
    const ToolRun one = run("init blade.psd -o b.shot.json", dir);
    ASSERT_EQ(one.status, 0) << one.all;
    EXPECT_NE(one.all.find("b.rig.json (1 bone); next: dyntex run b.shot.json"), std::string::npos) << one.all;
    EXPECT_FALSE(layers[0].contains("clipped_to"));
    EXPECT_EQ(layers[1].at("bones"), 0);
    EXPECT_EQ(layers[1].at("clipped_to"), "stem");
    EXPECT_EQ(layers[1].at("moves_with"), "stem");
    const ToolRun text = run("inspect c.shot.json", dir);
    EXPECT_NE(text.all.find("0 bones, clipped to 'stem', moves with it"), std::string::npos) << text.all;
}

// A group at 50 % over two overlapping stems (white, and black over it) fades as one picture:
// `init` finds the layers adding up to the file's picture made that way (black at 50 % where
// they overlap, as psd-tools composites the file too), and `inspect` lists the group.
TEST_F(RigCli, FadedGroupsFadeAsOnePicture) {
    PsdDocument doc;
    doc.width = 64;
    doc.height = 160;
    const PsdLayer end = psd_group_end();
    const PsdLayer white = white_layer("white", 20, 10, 12, 140);
    PsdLayer black = white;
    black.name = "black";
    black.x = 26;
    for (std::size_t i = 0; i < black.rgba.size(); i += 4) black.rgba[i] = black.rgba[i + 1] = black.rgba[i + 2] = 0;
    PsdLayer group = psd_group("grp", 0.5);  // 128/255
    doc.layers = {end, white, black, group};
    doc.composite.assign(static_cast<std::size_t>(doc.width) * doc.height * 4, 0);
    for (int y = 10; y < 150; ++y)
        for (int x = 20; x < 38; ++x) {
            std::uint8_t* p = &doc.composite[(static_cast<std::size_t>(y) * doc.width + x) * 4];
            const std::uint8_t v = x < 26 ? 255 : 0;
            p[0] = p[1] = p[2] = v;
            p[3] = 128;
        }
    ASSERT_TRUE(write_psd((dir / "faded.psd").string(), doc));
    const ToolRun r = run("init faded.psd -o f.shot.json", dir);
    ASSERT_EQ(r.status, 0) << r.all;
    EXPECT_EQ(r.all.find("do not add up"), std::string::npos) << r.all;
    const ToolRun ins = run("inspect --json f.shot.json", dir);
    ASSERT_EQ(ins.status, 0) << ins.all;
    const auto j = nlohmann::json::parse(ins.out);
    ASSERT_EQ(j.at("layer_groups").size(), 1u);
    const auto& g = j.at("layer_groups")[0];
    EXPECT_EQ(g.at("name"), "grp");
    EXPECT_NEAR(g.at("opacity").get<double>(), 128.0 / 255.0, 1e-6);
    EXPECT_EQ(g.at("blend"), "pass through");
    EXPECT_EQ(g.at("layers"), nlohmann::json::array({"white", "black"}));
    const ToolRun text = run("inspect f.shot.json", dir);
    EXPECT_NE(text.all.find("group 'grp' (pass through, 50 %) composites as one picture: white black"), std::string::npos) << text.all;
    // The plates say so too, for a compositor's script: each layer part its group, the composite
    // part the groups that composite as one picture (as OpenEXR's exrheader lists them).
    ASSERT_EQ(run("render f.shot.json --rest --frames 1001 -o p.####.exr", dir).status, 0);
    int hdr_status = -1;
    const std::string hdr = command_output("exrheader '" + (dir / "p.1001.exr").string() + "' 2>&1", hdr_status);
    ASSERT_EQ(hdr_status, 0) << hdr;
    EXPECT_NE(hdr.find("dyntex:group (type string): \"grp\""), std::string::npos) << hdr;
    EXPECT_NE(hdr.find(R"(dyntex:layerGroups (type string): "[{"name":"grp",)"), std::string::npos) << hdr;
    // And the exports: in USD the group's layers sit in a Scope of its name, in glTF each mesh
    // node names its group (tinygltf reads it back).
    ASSERT_EQ(run("export f.shot.json --rest -o f.usda", dir).status, 0);
    std::ifstream usda(dir / "f.usda");
    const std::string usd((std::istreambuf_iterator<char>(usda)), {});
    const std::size_t scope = usd.find("def Scope \"grp\"");
    ASSERT_NE(scope, std::string::npos) << usd.substr(0, 2000);
    EXPECT_LT(scope, usd.find("def Mesh \"white\""));
    EXPECT_LT(usd.find("def Mesh \"white\""), usd.find("def Mesh \"black\""));
    // ...saying how the plates composite it: faded as one picture.
    const std::string scope_head = usd.substr(scope, usd.find('{', usd.find("customData", scope) + 11) - scope + 200);
    EXPECT_NE(scope_head.find("string blend = \"pass through\""), std::string::npos) << scope_head;
    EXPECT_NE(scope_head.find("float opacity = 0.50196"), std::string::npos) << scope_head;
    ASSERT_EQ(run("export f.shot.json --rest -o f.glb", dir).status, 0);
    tinygltf::Model model;
    tinygltf::TinyGLTF loader;
    std::string err, warn;
    ASSERT_TRUE(loader.LoadBinaryFromFile(&model, &err, &warn, (dir / "f.glb").string())) << err;
    int grouped = 0;
    for (const auto& n : model.nodes)
        if (n.mesh >= 0 && n.extras.Has("dyntex:group")) grouped += n.extras.Get("dyntex:group").Get<std::string>() == "grp";
    EXPECT_EQ(grouped, 2);
    ASSERT_TRUE(model.scenes[0].extras.Has("dyntex:layerGroups"));
    EXPECT_EQ(model.scenes[0].extras.Get("dyntex:layerGroups").Get(0).Get("name").Get<std::string>(), "grp");
    // The same layers over a picture made by fading each layer apart (white showing through the
    // black: grey 85 at alpha 191 where they overlap): they do not add up to that.
    for (int y = 10; y < 150; ++y)
        for (int x = 26; x < 32; ++x) {
            std::uint8_t* p = &doc.composite[(static_cast<std::size_t>(y) * doc.width + x) * 4];
            p[0] = p[1] = p[2] = 85;
            p[3] = 191;
        }
    ASSERT_TRUE(write_psd((dir / "apart.psd").string(), doc));
    const ToolRun a = run("init apart.psd -o a.shot.json", dir);
    ASSERT_EQ(a.status, 0) << a.all;
    EXPECT_NE(a.all.find("do not add up"), std::string::npos) << a.all;
}

// A multi-part EXR painting (a part a layer, as a compositing package or dyntex's own plates
// write them) is a painting too, as a shot's /layers/exr already was: here the grass's rest plate,
// whose layer parts init rigs again; that shot's rest render gives the plate's composite back
// (within half float's rounding: the parts are stored as half).
TEST_F(RigCli, InitTakesAMultipartExrPainting) {
    const std::string grass = (kExamples / "grass" / "grass.shot.json").string();
    ASSERT_EQ(run("-q render '" + grass + "' --rest --frames 1001 -o rest.####.exr", dir).status, 0);
    const ToolRun r = run("init rest.1001.exr -o e.shot.json", dir);
    ASSERT_EQ(r.status, 0) << r.all;
    EXPECT_NE(r.all.find("layer 'grass_front':"), std::string::npos) << r.all;
    auto shot = load_shot((dir / "e.shot.json").string());
    ASSERT_TRUE(shot) << shot.error().to_string();
    EXPECT_EQ(shot->layer_source, LayerSource::MultipartExr);
    EXPECT_GT(shot->rig.bones.size(), 10u);
    ASSERT_EQ(run("-q render e.shot.json --rest --single-part --frames 1001 -o again.####.exr", dir).status, 0);
    auto read = [&](const std::string& f) {
        auto in = OIIO::ImageInput::open((dir / f).string());
        std::vector<float> px;
        if (!in) return px;
        px.resize(static_cast<std::size_t>(in->spec().width) * in->spec().height * 4);
        if (!in->read_image(0, 0, 0, 4, OIIO::TypeDesc::FLOAT, px.data())) px.clear();
        return px;
    };
    const std::vector<float> a = read("rest.1001.exr"), b = read("again.1001.exr");
    ASSERT_EQ(a.size(), 1280u * 720u * 4u);
    ASSERT_EQ(b.size(), a.size());
    float worst = 0;
    for (std::size_t i = 0; i < a.size(); ++i) worst = std::max(worst, std::abs(a[i] - b[i]));
    EXPECT_LT(worst, 1.0f / 1024) << worst;
    EXPECT_EQ(run("init r.exr -o x.shot.json", dir).status, 1);  // not there
}

// Not a painting: a text file named .psd, a truncated PSD, a file of another kind. Exit 1, a
// message naming the file, nothing written.
TEST_F(RigCli, InitRefusesWhatIsNotAPaintingAndWritesNothing) {
    const fs::path src = fs::temp_directory_path() / ("dyntex_rigcli_inputs_" + std::to_string(::getpid()));
    fs::create_directories(src);
    { std::ofstream(src / "notes.psd") << "this is not a photoshop file\n"; }
    {
        std::ifstream in(kExamples / "grass" / "grass.psd", std::ios::binary);
        std::string bytes((std::istreambuf_iterator<char>(in)), {});
        std::ofstream(src / "truncated.psd", std::ios::binary) << bytes.substr(0, bytes.size() / 3);
    }
    { std::ofstream(src / "picture.txt") << "hello\n"; }
    for (const char* f : {"notes.psd", "truncated.psd", "picture.txt"}) {
        SCOPED_TRACE(f);
        const ToolRun r = run("init '" + (src / f).string() + "' -o out/x.shot.json", dir);
        EXPECT_EQ(r.status, 1) << r.all;
        EXPECT_NE(r.all.find(f), std::string::npos) << r.all;
        EXPECT_EQ(file_count(), 0u) << r.all;
    }
    fs::remove_all(src);
}

// PSDs no one here drew: each either makes a shot that loads, or is refused with exit 1 and a
// message naming the file; within a bounded time (the reader's own time bound); never a crash.
TEST_F(RigCli, InitOnThirdPartyPsdsWorksOrRefusesClearly) {
    const fs::path td = fs::path(DYNTEX_SHARED_DIR) / "testdata" / "psd-tools";
    if (!fs::exists(td)) GTEST_SKIP() << "no " << td;
    int made = 0, refused = 0;
    for (const auto& e : fs::directory_iterator(td)) {
        if (e.path().extension() != ".psd") continue;
        const std::string name = e.path().filename().string();
        SCOPED_TRACE(name);
        const fs::path out = dir / (e.path().stem().string() + ".shot.json");
        const ToolRun r = run("init '" + e.path().string() + "' -o '" + out.string() + "'", dir);
        ASSERT_TRUE(r.status == 0 || r.status == 1) << r.all;
        if (r.status == 0) {
            ++made;
            auto shot = load_shot(out.string());
            EXPECT_TRUE(shot) << shot.error().to_string();
        } else {
            ++refused;
            EXPECT_NE(r.all.find(name), std::string::npos) << r.all;
            EXPECT_FALSE(fs::exists(out));
        }
        // 16- and 32-bit layers are decoded (psd_deep): these 5 px files are refused only for being
        // too small to carry a bone, not for their depth.
        if (name.find("16bit") != std::string::npos || name.find("32bit") != std::string::npos) {
            EXPECT_EQ(r.all.find("which OpenImageIO 2.4 skips"), std::string::npos) << r.all;
        }
    }
    EXPECT_GT(made, 0);
    EXPECT_GT(refused, 0);
}

// Two stems in two groups, both layers named "stem" (as Photoshop allows): `init` rigs each on
// its own layer (the upper called "stem #2"), so both move, and `inspect` shows their bones.
TEST_F(RigCli, InitRigsLayersThatShareAName) {
    PsdDocument doc;
    doc.width = 96;
    doc.height = 160;
    const PsdLayer a = white_layer("stem", 20, 10, 8, 140), b = white_layer("stem", 64, 10, 8, 140);
    doc.layers = {psd_group_end(), a, psd_group("left"), psd_group_end(), b, psd_group("right")};
    ASSERT_TRUE(write_psd((dir / "twins.psd").string(), doc));
    const ToolRun r = run("init twins.psd -o t.shot.json", dir);
    ASSERT_EQ(r.status, 0) << r.all;
    EXPECT_NE(r.all.find("layer 'stem' in group 'right' shares its name with a layer below it: it is called 'stem #2' here"),
              std::string::npos)
        << r.all;
    const ToolRun ins = run("inspect --json t.shot.json", dir);
    ASSERT_EQ(ins.status, 0) << ins.all;
    const auto j = nlohmann::json::parse(ins.out);
    const auto& layers = j.at("layers");
    ASSERT_EQ(layers.size(), 2u);
    EXPECT_EQ(layers[0].at("name"), "stem");
    EXPECT_EQ(layers[1].at("name"), "stem #2");
    EXPECT_GT(layers[0].at("bones").get<int>(), 0);
    EXPECT_GT(layers[1].at("bones").get<int>(), 0);
    EXPECT_EQ(layers[0].at("bones"), layers[1].at("bones"));
}
