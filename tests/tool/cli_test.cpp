// The dyntex command line as a user meets it: exit codes, messages, nothing half-written.
#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <sys/wait.h>

#include <nlohmann/json.hpp>

#include "dyntex/formats/plate_writer.hpp"

namespace fs = std::filesystem;

namespace {

struct CommandResult {
    int status = -1;
    std::string output;  // stdout and stderr together
};

// What a shell command prints (stdout and stderr together) and its exit status.
CommandResult run_shell(const std::string& cmd) {
    CommandResult r;
    FILE* pipe = popen((cmd + " 2>&1").c_str(), "r");
    std::array<char, 4096> buf{};
    while (std::size_t n = std::fread(buf.data(), 1, buf.size(), pipe)) r.output.append(buf.data(), n);
    const int raw = pclose(pipe);
    r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
    return r;
}

CommandResult run_tool(const std::string& args, const fs::path& cwd) {
    return run_shell("cd '" + cwd.string() + "' && '" + std::string(DYNTEX_TOOL) + "' " + args);
}

// Where pipeline_examples/<example>/<file> is, and the file as JSON (a rig to change and write).
std::string example_path(const std::string& example, const std::string& file) {
    return std::string(DYNTEX_SOURCE_DIR) + "/pipeline_examples/" + example + "/" + file;
}
nlohmann::json example_json(const std::string& example, const std::string& file) {
    return nlohmann::json::parse(std::ifstream(example_path(example, file)));
}

// An example shot as JSON, its painting and rig paths made absolute so that a changed copy can be
// written into a test's folder.
nlohmann::json example_shot(const std::string& example, const std::string& file) {
    nlohmann::json shot = example_json(example, file);
    shot["layers"]["psd"] = example_path(example, shot["layers"]["psd"].get<std::string>());
    shot["rig"] = example_path(example, shot["rig"].get<std::string>());
    return shot;
}

class Cli : public ::testing::Test {
protected:
    fs::path dir;
    void SetUp() override {
        // The pid too: two checkouts' test runs on one machine must not share a folder.
        dir = fs::temp_directory_path() / (std::string("dyntex_cli_") + ::testing::UnitTest::GetInstance()->current_test_info()->name() +
                                           "_" + std::to_string(::getpid()));
        fs::remove_all(dir);
        fs::create_directories(dir);
    }
    void TearDown() override { fs::remove_all(dir); }
    // The bytes of file `p` (a path relative to dir, or absolute); empty when it cannot be read.
    std::string bytes(const fs::path& p) const {
        std::ifstream in(dir / p, std::ios::binary);
        return std::string(std::istreambuf_iterator<char>(in), {});
    }
    // --set options for a short grass loop (0.5 s, 12 frames) whose outputs go to dir/out
    // (outputs.directory is relative to the shot's folder: the test's own, absolute).
    std::string short_grass_loop() const {
        return " --set /outputs/directory=" + (dir / "out").string() + " --set /loop/period=0.5 --set /wind/spectrum/max_hz=12";
    }
    // <stem>.shot.json in dir: the grass example with `rig` (a changed copy of its rig) as its
    // rig, written beside it as <stem>.rig.json.
    void write_grass_with_rig(const std::string& stem, const nlohmann::json& rig) const {
        nlohmann::json shot = example_shot("grass", "grass.shot.json");
        shot["rig"] = stem + ".rig.json";
        std::ofstream(dir / (stem + ".shot.json")) << shot.dump();
        std::ofstream(dir / (stem + ".rig.json")) << rig.dump();
    }
    // Every file below dir, to show that a failed command created nothing.
    std::vector<std::string> listing() const {
        std::vector<std::string> out;
        for (const auto& e : fs::recursive_directory_iterator(dir)) out.push_back(e.path().string());
        std::sort(out.begin(), out.end());
        return out;
    }
};

}  // namespace

TEST_F(Cli, VersionAndHelp) {
    CommandResult v = run_tool("--version", dir);
    EXPECT_EQ(v.status, 0);
    EXPECT_NE(v.output.find("dyntex "), std::string::npos);
    for (const char* sub : {"run", "inspect", "init", "rig", "bake", "pose", "wind", "render", "export"}) {
        CommandResult h = run_tool(std::string(sub) + " --help", dir);
        EXPECT_EQ(h.status, 0) << sub;
        EXPECT_NE(h.output.find(sub), std::string::npos) << sub;
    }
}

// A misspelt subcommand is named, with the nearest one (CLI11 said only "A subcommand is
// required"); a word near none lists them all. Exit 2, as any usage error.
TEST_F(Cli, AMisspeltSubcommandSaysWhichItMeant) {
    auto says = [&](const std::string& cmd, const std::string& words) {
        const CommandResult r = run_tool(cmd, dir);
        EXPECT_EQ(r.status, 2) << cmd << ": " << r.output;
        EXPECT_NE(r.output.find(words), std::string::npos) << cmd << ": " << r.output;
    };
    says("-q rendr x.shot.json", "dyntex: 'rendr' is not a subcommand; did you mean 'render'?");
    says("-j 2 frobnicate", "'frobnicate' is not a subcommand (the subcommands: run, inspect, check, init, rig, bake, pose, "
                            "wind, render, export;");
    // No subcommand at all, and a bad global option, keep CLI11's own words.
    says("-q", "A subcommand is required");
    says("-j bad render x.shot.json", "--threads");
    // A misspelt option: the subcommand's nearest (or a global one), even where CLI11 would first
    // have said that a required option is missing.
    const std::string grass = example_path("grass", "grass.shot.json");
    says("render " + grass + " --framse 1001", "dyntex render: '--framse' is not an option; did you mean '--frames'?");
    says("export " + grass + " --usd-mod skel", "dyntex export: '--usd-mod' is not an option; did you mean '--usd-mode'?");
    says("render " + grass + " --thread 2", "did you mean '--threads'?");
    says("render " + grass + " --zzzzzzzz", "--zzzzzzzz");
    // A subcommand's own option before the subcommand: where it goes, not "did you mean" itself.
    says("--frames 1001 render " + grass, "dyntex: '--frames' is an option of dyntex render: give it after 'render'");
}

// Without --motion, render, export and pose read the shot's own motion file (outputs.motion
// under outputs.directory, where bake and run write it) and say so; before there is one, the
// usage error says where it would be and what writes it.
TEST_F(Cli, WithoutMotionTheShotsOwnMotionFileIsRead) {
    const std::string grass = example_path("grass", "grass.shot.json");
    const std::string own = (dir / "out" / "grass" / "grass.motion.json").string();
    for (const std::string& cmd : {"render " + grass + " --frames 1001", "export " + grass + " -o g.glb", "pose " + grass}) {
        const CommandResult r = run_tool(cmd, dir);
        EXPECT_EQ(r.status, 2) << cmd << ": " << r.output;
        EXPECT_NE(r.output.find("--motion: no motion file given, and the shot's own (" + own + ") is not there: dyntex bake"),
                  std::string::npos)
            << cmd << ": " << r.output;
    }
    EXPECT_FALSE(fs::exists(dir / "g.glb"));
    // A --motion that is not there is bad input, said before the painting loads.
    for (const std::string& cmd :
         {"render " + grass + " --frames 1001 --motion nope.motion.json", "pose " + grass + " --motion nope.motion.json"}) {
        const CommandResult r = run_tool(cmd, dir);
        EXPECT_EQ(r.status, 1) << cmd << ": " << r.output;
        EXPECT_NE(r.output.find("nope.motion.json: file not found"), std::string::npos) << cmd << ": " << r.output;
    }
    EXPECT_NE(run_tool("inspect " + grass, dir).output.find("  motion: grass.motion.json (not baked yet)\n"), std::string::npos);
    ASSERT_EQ(run_tool("-q bake " + grass, dir).status, 0);
    ASSERT_TRUE(fs::exists(own));
    EXPECT_NE(run_tool("inspect " + grass, dir).output.find("  motion: grass.motion.json (baked)\n"), std::string::npos);
    // The same plate as with --motion naming that file.
    CommandResult r = run_tool("render " + grass + " --frames 1001 -o a.####.exr", dir);
    ASSERT_EQ(r.status, 0) << r.output;
    EXPECT_NE(r.output.find("motion: " + own + " (the shot's outputs.motion"), std::string::npos) << r.output;
    ASSERT_EQ(run_tool("-q render " + grass + " --frames 1001 --motion " + own + " -o b.####.exr", dir).status, 0);
    EXPECT_EQ(bytes("a.1001.exr"), bytes("b.1001.exr"));
    r = run_tool("-q pose " + grass + " --times 0.5", dir);
    ASSERT_EQ(r.status, 0) << r.output;
    EXPECT_EQ(r.output, run_tool("-q pose " + grass + " --times 0.5 --motion " + own, dir).output);
    EXPECT_EQ(run_tool("-q export " + grass + " -o g.glb", dir).status, 0);
    EXPECT_TRUE(fs::exists(dir / "g.glb"));
}

// The global options may follow the subcommand too: `dyntex inspect SHOT -q --json -j 1` is
// `dyntex -q -j 1 inspect SHOT --json`.
TEST_F(Cli, GlobalOptionsMayFollowTheSubcommand) {
    const std::string grass = example_path("grass", "grass.shot.json");
    const CommandResult before = run_tool("-q -j 1 inspect " + grass + " --json", dir);
    const CommandResult after = run_tool("inspect " + grass + " --json -q -j 1", dir);
    ASSERT_EQ(before.status, 0) << before.output;
    ASSERT_EQ(after.status, 0) << after.output;
    EXPECT_EQ(after.output, before.output);
    const CommandResult loud = run_tool("bake " + grass + " -o m.motion.json --stats", dir);
    ASSERT_EQ(loud.status, 0) << loud.output;
    const CommandResult quiet = run_tool("bake " + grass + " -o m2.motion.json --quiet", dir);
    ASSERT_EQ(quiet.status, 0) << quiet.output;
    EXPECT_LT(quiet.output.size(), loud.output.size()) << quiet.output;
    EXPECT_EQ(quiet.output, "") << quiet.output;
}

TEST_F(Cli, BadUsageExitsTwo) {
    EXPECT_EQ(run_tool("", dir).status, 2);
    EXPECT_EQ(run_tool("no-such-subcommand", dir).status, 2);
    EXPECT_EQ(run_tool("inspect", dir).status, 2);  // missing the shot
    EXPECT_EQ(run_tool("inspect a.shot.json --no-such-flag", dir).status, 2);
    EXPECT_EQ(run_tool("-j -5 inspect a.shot.json", dir).status, 2);
    // NaN passed CLI11's range checks (a blur of NaN degrees rendered as none).
    for (const char* opt : {"render a.shot.json --motion m.motion.json --shutter nan", "render a.shot.json --rest --scale nan",
                            "bake a.shot.json --error-px nan", "rig a.shot.json --auto -o r.rig.json --spur nan"}) {
        const CommandResult r = run_tool(opt, dir);
        EXPECT_EQ(r.status, 2) << opt << ": " << r.output;
        EXPECT_NE(r.output.find("'nan' is not a number"), std::string::npos) << r.output;
    }
    // NaN and infinity are not times (pose printed null positions with exit 0).
    for (const char* t : {"nan", "0,inf", ","}) {
        const CommandResult pose = run_tool(std::string("pose a.shot.json --rest --times ") + t, dir);
        EXPECT_EQ(pose.status, 2) << t;
        EXPECT_NE(pose.output.find("--times: "), std::string::npos) << pose.output;
    }
    // An empty item in a list is a value left out, not skipped: "0,,1" was read as "0,1".
    for (const char* t : {"0,,1", "0,1,", ",0"}) {
        const CommandResult pose = run_tool(std::string("pose a.shot.json --rest --times ") + t, dir);
        EXPECT_EQ(pose.status, 2) << t << ": " << pose.output;
        EXPECT_NE(pose.output.find("--times: '" + std::string(t) + "' has an empty item"), std::string::npos) << pose.output;
    }
    const std::string grass = example_path("grass", "grass.shot.json");
    for (const char* f : {"1001,,1005", "1001-1003,"}) {
        const CommandResult r = run_tool("render " + grass + " --rest -o p.####.exr --frames " + f, dir);
        EXPECT_EQ(r.status, 2) << f << ": " << r.output;
        EXPECT_NE(r.output.find("--frames " + std::string(f) + ": an item is empty"), std::string::npos) << r.output;
        EXPECT_FALSE(fs::exists(dir / "p.1001.exr"));
    }
    // --usd-mode is the USD writer's: with a glTF output it did nothing.
    const CommandResult glb_mode = run_tool("export " + grass + " --rest --usd-mode pointcache -o g.glb", dir);
    EXPECT_EQ(glb_mode.status, 2) << glb_mode.output;
    EXPECT_NE(glb_mode.output.find("--usd-mode pointcache: applies to a USD export (.usda, .usdz), not g.glb"), std::string::npos)
        << glb_mode.output;
    EXPECT_FALSE(fs::exists(dir / "g.glb"));
    // Options that the rest of the command line makes do nothing are usage errors, before any work.
    // (CLI11 names a clash either way round: "--a excludes --b" or "--b excludes --a".)
    struct Unused { std::string cmd; std::vector<std::string> said; };
    const std::vector<std::string> rest_motion = {"--rest", "--motion", " excludes "};
    for (const Unused& u : std::vector<Unused>{
             {"render " + grass + " --rest --motion " + grass + " -o p.####.exr", rest_motion},
             {"export " + grass + " --rest --motion " + grass + " -o p.glb", rest_motion},
             {"pose " + grass + " --rest --motion " + grass, rest_motion},
             {"rig " + grass + " --bone-length 20 -o r.rig.json", {"--bone-length requires --auto"}},
             {"rig " + grass + " --spur 5 -o r.rig.json", {"--spur requires --auto"}},
             {"bake " + example_path("person", "person_walk.shot.json") + " --solver superposition -o w.motion.json",
              {"--solver: applies to a plant's bake (modal beams); this shot's dynamics is a walk"}},
             {"bake " + example_path("person", "person_walk.shot.json") + " --error-px 0.1 -o w.motion.json",
              {"--error-px: applies to a plant's bake"}},
             {"inspect p.1001.exr --motion m.motion.json",
              {"--motion: tells whether a motion file fits a shot; a plate is inspected on its own"}},
             {"run " + grass + " --no-plates --preview --output-dir out", {"--no-plates", "--preview", " excludes "}},
             {"run " + grass + " --no-plates --frames 1001 --output-dir out", {"--no-plates", "--frames", " excludes "}},
             {"run " + grass + " --no-plates --compression piz --output-dir out", {"--no-plates", "--compression", " excludes "}},
             {"run " + grass + " --shutter 180 --shutter-samples 1 --output-dir out", {"--shutter-samples: Value 1 not in range 2 to 256"}},
             // The plates' options that only the shot can tell are wrong stop run before it bakes:
             // no motion file is written (plate_request_usable()).
             {"run " + grass + " --dwa-level 50 --output-dir out", {"--dwa-level: applies to the dwaa and dwab compressions, not zip"}},
             {"run " + grass + " --zip-level 3 --compression piz --output-dir out", {"--zip-level: applies to the zip, zips"}},
             {"run " + grass + " --frames 1001-1000 --output-dir out", {"--frames 1001-1000: '1001-1000' is an empty range"}},
             {"run " + grass + " --shutter-offset 1 --output-dir out", {"--shutter-offset: applies to a motion-blurred render"}},
             {"run " + grass + " --timecode 25:00:00:00 --output-dir out", {"--timecode 25:00:00:00"}},
             {"run " + grass + " --metadata a=1 --metadata a=2 --output-dir out", {"'a' is given twice"}},
             {"run " + grass + " --aces-container --float --output-dir out", {"--aces-container", "not with --float"}}}) {
        const auto before = listing();
        const CommandResult r = run_tool(u.cmd, dir);
        EXPECT_EQ(r.status, 2) << u.cmd << ": " << r.output;
        for (const std::string& said : u.said) EXPECT_NE(r.output.find(said), std::string::npos) << u.cmd << ": " << r.output;
        EXPECT_EQ(listing(), before) << u.cmd << " wrote files";
    }
    const CommandResult pts = run_tool("wind a.shot.json --points '1,2;;3,4' --times 0", dir);
    EXPECT_EQ(pts.status, 2) << pts.output;
    EXPECT_NE(pts.output.find("--points: '1,2;;3,4' has an empty point"), std::string::npos) << pts.output;
    // Plates are OpenEXR whatever the pattern says; a .png pattern is a usage error, before any work.
    const CommandResult png = run_tool("render a.shot.json --rest -o p.####.png", dir);
    EXPECT_EQ(png.status, 2);
    EXPECT_NE(png.output.find("-o p.####.png: plates are OpenEXR files: end the pattern in .exr"), std::string::npos) << png.output;
}

TEST_F(Cli, BadShotsExitOneNameFilePointerReasonAndCreateNothing) {
    std::ofstream(dir / "art.psd") << "x";
    const std::string rig = R"("rig": {"nodes": [{"pos": [0, 10], "fixed": true}, {"pos": [0, 0]}], "bones": [{"from": 0, "to": 1, "layer": "a"}]})";
    struct Case { const char* name; std::string text; const char* pointer; const char* reason; };
    const std::vector<Case> cases = {
        {"misspelt", R"({"layers": {"psd": "art.psd"}, )" + rig + R"(, "loop": {"perod": 4}})", "/loop/perod", "did you mean 'period'"},
        {"wrongtype", R"({"layers": {"psd": "art.psd"}, )" + rig + R"(, "loop": {"period": "4"}})", "/loop/period", "string"},
        {"zerofps", R"({"layers": {"psd": "art.psd"}, )" + rig + R"(, "loop": {"fps": 0}})", "/loop/fps",
         "Expected number greater than 0 (found integer 0)"},
        {"hugefps", R"({"layers": {"psd": "art.psd"}, )" + rig + R"(, "loop": {"fps": 1e11}})", "/loop/fps", "1000"},
        {"missinglayers", R"({"layers": {"psd": "gone.psd"}, )" + rig + R"(})", "/layers/psd", "file not found"},
        {"pngplates", R"({"layers": {"psd": "art.psd"}, )" + rig + R"(, "outputs": {"plates": "p.####.png"}})", "/outputs/plates",
         "not of the form this field takes: plate pattern under directory; {name}, #### or %04d (default plates/{name}.####.exr); plates are OpenEXR"},
        {"objgltf", R"({"layers": {"psd": "art.psd"}, )" + rig + R"(, "outputs": {"gltf": "scene.obj"}})", "/outputs/gltf", ".glb or .gltf"},
    };
    const auto before = listing();
    for (const Case& c : cases) {
        const fs::path shot = dir / (std::string(c.name) + ".shot.json");
        std::ofstream(shot) << c.text;
        const auto with_shot = listing();
        for (const char* sub : {"inspect", "run", "bake"}) {
            CommandResult r = run_tool(std::string(sub) + " " + shot.string() + (std::string(sub) == "bake" ? " -o m.motion.json" : ""), dir);
            EXPECT_EQ(r.status, 1) << sub << " " << c.name << ": " << r.output;
            EXPECT_NE(r.output.find(shot.string()), std::string::npos) << r.output;
            EXPECT_NE(r.output.find(c.pointer), std::string::npos) << r.output;
            EXPECT_NE(r.output.find(c.reason), std::string::npos) << r.output;
            EXPECT_EQ(listing(), with_shot) << sub << " " << c.name << " left files behind";
        }
    }
    (void)before;
    // A folder named as a shot or motion file (it opens as a stream and reads as empty JSON).
    fs::create_directory(dir / "folder.shot.json");
    for (const std::string& cmd : {std::string("inspect folder.shot.json"), std::string("run folder.shot.json"), "render " +
                                  example_path("grass", "grass.shot.json") + " --motion folder.shot.json -o p.####.exr"}) {
        const CommandResult r = run_tool(cmd, dir);
        EXPECT_EQ(r.status, 1) << cmd << ": " << r.output;
        EXPECT_NE(r.output.find("folder.shot.json: is a folder, not a file"), std::string::npos) << r.output;
    }
}

// A layer colour space the config lacks is the shot's error, at its pointer (it was put on the
// painting's file, as if the PSD were at fault).
// The same for the working and output spaces (inspect blamed the painting for an unknown working
// space, and passed an unknown output space).
TEST_F(Cli, UnknownLayerColourSpaceIsTheShotsError) {
    for (const char* pointer : {"/layer_colorspace", "/colour/working_space", "/colour/output_space"}) {
        nlohmann::json shot = example_shot("grass", "grass.shot.json");
        shot[nlohmann::json::json_pointer(pointer)] = "Display P3";
        std::ofstream(dir / "p3.shot.json") << shot.dump();
        for (const char* cmd : {"render p3.shot.json --rest --frames 1001 -o p.####.exr", "export p3.shot.json --rest -o p.glb",
                                "inspect p3.shot.json"}) {
            const CommandResult r = run_tool(cmd, dir);
            EXPECT_EQ(r.status, 1) << r.output;
            EXPECT_NE(r.output.find(std::string("p3.shot.json: ") + pointer + ": colour space 'Display P3' is not in the OCIO config"),
                      std::string::npos)
                << cmd << ": " << r.output;
        }
    }
}

TEST_F(Cli, DisplayReferredWorkingSpaceIsRefused) {
    // Blending and filtering happen in the working space; an encoded one would change the picture.
    std::ofstream(dir / "art.psd") << "x";
    const fs::path shot = dir / "srgb.shot.json";
    std::ofstream(shot) << R"({"layers": {"psd": "art.psd"}, "rig": {"nodes": [{"pos": [0, 10], "fixed": true}, {"pos": [0, 0]}],
        "bones": [{"from": 0, "to": 1, "layer": "a"}]}, "colour": {"working_space": "sRGB - Texture"}})";
    const auto with_shot = listing();
    for (const char* sub : {"inspect", "run", "render --rest"}) {
        CommandResult r = run_tool(std::string(sub) + " " + shot.string(), dir);
        EXPECT_EQ(r.status, 1) << sub << ": " << r.output;
        EXPECT_NE(r.output.find(shot.string()), std::string::npos) << r.output;
        EXPECT_NE(r.output.find("/colour/working_space"), std::string::npos) << r.output;
        EXPECT_NE(r.output.find("not scene-linear"), std::string::npos) << r.output;
        EXPECT_EQ(listing(), with_shot) << sub << " left files behind";
    }
}

TEST_F(Cli, LayerReaderNotesReachTheUser) {
    // adjustments__huesaturation_colorize_rgb.psd (psd-tools' suite) has a Hue/Saturation
    // adjustment layer, which dyntex skips, so its layers do not add up to its flattened picture:
    // a user must be told, by init and inspect (text and JSON), and the skip by the commands that
    // render from the layers too.
    const std::string psd = std::string(DYNTEX_SHARED_DIR) + "/testdata/psd-tools/adjustments__huesaturation_colorize_rgb.psd";
    const std::string shot = (dir / "adj.shot.json").string();
    const std::string skipped = "layer 'Hue/Saturation 1' skipped: it has no pixels (an adjustment";
    CommandResult init = run_tool("init '" + psd + "' -o " + shot, dir);
    ASSERT_EQ(init.status, 0) << init.output;
    EXPECT_NE(init.output.find("note: " + psd + ": " + skipped), std::string::npos) << init.output;
    EXPECT_NE(init.output.find("note: " + psd + ": the layers do not add up to the file's flattened picture"), std::string::npos)
        << init.output;
    CommandResult text = run_tool("inspect " + shot, dir);
    ASSERT_EQ(text.status, 0) << text.output;
    EXPECT_NE(text.output.find("note     " + skipped), std::string::npos) << text.output;
    EXPECT_NE(text.output.find("note     the layers do not add up"), std::string::npos) << text.output;
    CommandResult json = run_tool("inspect --json " + shot + " 2>/dev/null", dir);
    ASSERT_EQ(json.status, 0) << json.output;
    EXPECT_NE(json.output.find("\"notes\": ["), std::string::npos) << json.output;
    EXPECT_NE(json.output.find("do not add up"), std::string::npos) << json.output;
    CommandResult render = run_tool("render --rest --frames 1001 -o " + (dir / "r.####.exr").string() + " " + shot, dir);
    ASSERT_EQ(render.status, 0) << render.output;
    EXPECT_NE(render.output.find(skipped), std::string::npos) << render.output;
    EXPECT_EQ(render.output.find("do not add up"), std::string::npos) << "render does not pay for the comparison";
    CommandResult quiet = run_tool("-q render --rest --frames 1001 -o " + (dir / "q.####.exr").string() + " " + shot, dir);
    ASSERT_EQ(quiet.status, 0) << quiet.output;
    EXPECT_EQ(quiet.output.find("note:"), std::string::npos) << quiet.output;
}

TEST_F(Cli, ExportsLeaveHiddenLayersOut) {
    // hidden-layer.psd (psd-tools' suite) hides 'Shape 2': the plates do not draw it, and the
    // glTF and USD a TD imports must not show it either.
    const std::string psd = std::string(DYNTEX_SHARED_DIR) + "/testdata/psd-tools/hidden-layer.psd";
    const std::string shot = (dir / "hidden.shot.json").string();
    ASSERT_EQ(run_tool("init '" + psd + "' -o " + shot, dir).status, 0);
    for (const char* out : {"h.gltf", "h.usda"}) {
        CommandResult r = run_tool("export " + shot + " --rest -o " + (dir / out).string(), dir);
        ASSERT_EQ(r.status, 0) << r.output;
        std::ifstream f(dir / out);
        const std::string text((std::istreambuf_iterator<char>(f)), {});
        EXPECT_NE(text.find("Shape_1"), std::string::npos) << out;
        EXPECT_EQ(text.find("Shape_2"), std::string::npos) << out;
    }
}

// `run` passes --memory-limit to its render: under a limit too small for two frames at once,
// -j 2 renders them one at a time and says so; the plates and the motion file are written.
TEST_F(Cli, RunRendersWithinItsMemoryLimit) {
    const std::string shot = std::string(DYNTEX_SOURCE_DIR) + "/pipeline_examples/grass/grass.shot.json";
    const CommandResult r = run_tool("-j 2 run " + shot + " --output-dir out --frames 1001-1002 --no-gltf --no-usd --memory-limit 1MB", dir);
    ASSERT_EQ(r.status, 0) << r.output;
    EXPECT_NE(r.output.find("render: 1 frame at a time, not 2"), std::string::npos) << r.output;
    EXPECT_TRUE(fs::exists(dir / "out" / "grass.motion.json")) << r.output;
    int plates = 0;
    for (const auto& e : fs::recursive_directory_iterator(dir / "out"))
        plates += e.path().extension() == ".exr";
    EXPECT_EQ(plates, 2) << r.output;
    EXPECT_EQ(run_tool("run " + shot + " --memory-limit plenty", dir).status, 2);
}

// A motion file baked for another shot (here a walk of 12 bones on the grass's 50) is refused by
// every tool that applies one, naming the motion file and what does not fit, and nothing is
// written; the grass's own motion renders.
TEST_F(Cli, MotionOfAnotherRigIsRefused) {
    const std::string ex = std::string(DYNTEX_SOURCE_DIR) + "/pipeline_examples/";
    const std::string grass = ex + "grass/grass.shot.json";
    ASSERT_EQ(run_tool("-q bake " + ex + "person/person_walk.shot.json -o walk.motion.json", dir).status, 0);
    ASSERT_EQ(run_tool("-q bake " + grass + " -o grass.motion.json", dir).status, 0);
    const auto before = listing();
    for (const std::string& cmd : {"render " + grass + " --motion walk.motion.json --frames 1001 -o p.####.exr",
                                  "export " + grass + " --motion walk.motion.json -o g.glb",
                                  "pose " + grass + " --motion walk.motion.json",
                                  "inspect --no-layers " + grass + " --motion walk.motion.json"}) {
        const CommandResult r = run_tool("-q " + cmd, dir);
        EXPECT_EQ(r.status, 1) << cmd << ": " << r.output;
        EXPECT_NE(r.output.find("walk.motion.json: /node_count: the motion was made for a rig of 13 nodes and 12 bones; "
                                "the shot's rig has 61 nodes and 50 bones"),
                  std::string::npos)
            << r.output;
        EXPECT_EQ(listing(), before) << cmd << " left files behind";
    }
    // inspect says what a fitting motion is: its source, loop and bake figures.
    const CommandResult ins = run_tool("inspect --no-layers --json " + grass + " --motion grass.motion.json", dir);
    ASSERT_EQ(ins.status, 0) << ins.output;
    const auto j = nlohmann::json::parse(ins.output);
    EXPECT_EQ(j.at("motion").at("source"), "plant");
    EXPECT_EQ(j.at("motion").at("frames"), 240);
    EXPECT_EQ(j.at("motion").at("channels"), 50);
    EXPECT_LE(j.at("motion").at("error_px").get<double>(), 0.05);
    EXPECT_GT(j.at("motion").at("max_tip_sway").get<double>(), 0.0);
    EXPECT_FALSE(j.at("motion").contains("note"));
    const CommandResult ok = run_tool("-q render " + grass + " --motion grass.motion.json --frames 1001 -o p.####.exr", dir);
    EXPECT_EQ(ok.status, 0) << ok.output;
    EXPECT_TRUE(fs::exists(dir / "p.1001.exr"));
}

// `run --skip-existing` bakes again, to the same motion, so the plates of the last run are its
// own and are kept: the render key does not change between processes for the same inputs.
TEST_F(Cli, RunAgainKeepsItsOwnPlates) {
    const std::string shot = std::string(DYNTEX_SOURCE_DIR) + "/pipeline_examples/grass/grass.shot.json";
    const std::string args = "run " + shot + " --output-dir out --frames 1001-1002 --no-gltf --no-usd";
    ASSERT_EQ(run_tool(args, dir).status, 0);
    const CommandResult again = run_tool(args + " --skip-existing", dir);
    ASSERT_EQ(again.status, 0) << again.output;
    EXPECT_NE(again.output.find("render: 2 complete plates kept (--skip-existing)"), std::string::npos) << again.output;
    EXPECT_EQ(again.output.find("other inputs"), std::string::npos) << again.output;
    // run --metadata, as render's: other header attributes make other plates.
    const CommandResult stamped = run_tool(args + " --skip-existing --metadata studio:shot=sq010", dir);
    ASSERT_EQ(stamped.status, 0) << stamped.output;
    EXPECT_NE(stamped.output.find("2 plates were made from other inputs or options"), std::string::npos) << stamped.output;
    const CommandResult header = run_shell("exrheader '" + (dir / "out" / "plates" / "grass.1001.exr").string() + "'");
    EXPECT_NE(header.output.find("studio:shot (type string): \"sq010\""), std::string::npos) << header.output;
    // run --cryptomatte and --view, as render's; a view the display lacks stops run before it bakes.
    const CommandResult ids = run_tool(args + " --skip-existing --metadata studio:shot=sq010 --cryptomatte --preview --view Raw", dir);
    ASSERT_EQ(ids.status, 0) << ids.output;
    const CommandResult with_ids = run_shell("exrheader '" + (dir / "out" / "plates" / "grass.1001.exr").string() + "'");
    EXPECT_NE(with_ids.output.find("CryptoLayer00.R, 32-bit floating-point"), std::string::npos) << with_ids.output;
    EXPECT_NE(dyntex::preview_png_key((dir / "out" / "plates" / "preview" / "grass.1001.png").string()).find("sRGB / Raw"), std::string::npos);
    const CommandResult bad_view = run_tool(args + " --preview --view Nope", dir);
    EXPECT_EQ(bad_view.status, 2) << bad_view.output;
    EXPECT_NE(bad_view.output.find("--view Nope"), std::string::npos) << bad_view.output;
    EXPECT_EQ(bad_view.output.find("bake:"), std::string::npos) << bad_view.output;
}

// run takes every plate option render takes (add_plate_options()), and they reach its plates:
// here a codec, float colour, the composite alone and a proxy scale, read back by exrheader.
TEST_F(Cli, RunTakesRendersPlateOptions) {
    const std::string shot = std::string(DYNTEX_SOURCE_DIR) + "/pipeline_examples/grass/grass.shot.json";
    const CommandResult r = run_tool("-q run " + shot + short_grass_loop() +
                                         " --output-dir out --frames 1001 --no-gltf --no-usd --compression piz --float"
                                         " --single-part --scale 0.5",
                                     dir);
    ASSERT_EQ(r.status, 0) << r.output;
    const fs::path plate = dir / "out" / "plates" / "grass.1001.exr";
    const CommandResult header = run_shell("exrheader '" + plate.string() + "'");
    ASSERT_EQ(header.status, 0) << header.output;
    EXPECT_NE(header.output.find("compression (type compression): piz"), std::string::npos) << header.output;
    EXPECT_NE(header.output.find("R, 32-bit floating-point"), std::string::npos) << header.output;
    EXPECT_EQ(header.output.find("part 1:"), std::string::npos) << header.output;  // one part
    // The proxy's display window is half the canvas's (grass: 1280 x 720).
    EXPECT_NE(header.output.find("displayWindow (type box2i): (0 0) - (639 359)"), std::string::npos) << header.output;
}

// Group parameters out of any physical range (f0 of 1e300 Hz, tau0 of 1e300 s: the solve
// overflowed to NaN, and bake wrote nulls with "max error 0 px") are the rig schema's errors at
// their pointer; A0 of 1e300 wrote a motion of 1e300 px. bake writes no motion. (bake_stage
// and write_motion still refuse a non-finite solve, naming the bone: MotionJson.NonFiniteValuesAreRefused.)
TEST_F(Cli, GroupParametersOutsideAnyPhysicalRangeAreRefused) {
    for (const auto& [key, value] : std::vector<std::pair<std::string, double>>{
             {"f0", 1e300}, {"f0", 1e-300}, {"tau0", 1e300}, {"A0", 1e300}}) {
        nlohmann::json rig = example_json("grass", "grass.rig.json");
        rig["groups"][0][key] = value;
        write_grass_with_rig("wild", rig);
        const CommandResult r = run_tool("bake wild.shot.json -o wild.motion.json", dir);
        EXPECT_EQ(r.status, 1) << key << " " << r.output;
        EXPECT_NE(r.output.find("wild.rig.json: /groups/0/" + key + ": Expected number"), std::string::npos) << r.output;
        EXPECT_FALSE(fs::exists(dir / "wild.motion.json")) << key;
    }
    // At the bounds' far ends the solve stays finite.
    nlohmann::json rig = example_json("grass", "grass.rig.json");
    for (auto& group : rig["groups"]) { group["f0"] = 1000; group["tau0"] = 10000; group["A0"] = 10; }
    write_grass_with_rig("wild", rig);
    const CommandResult far = run_tool("bake wild.shot.json -o wild.motion.json", dir);
    EXPECT_EQ(far.status, 0) << far.output;
    EXPECT_NE(far.output.find("sway beyond the linear beam's range"), std::string::npos) << far.output;
    // A wind past any hurricane is the schema's error, at its place.
    nlohmann::json shot = example_shot("grass", "grass.shot.json");
    shot["wind"]["mean_speed"] = 1e300;
    std::ofstream(dir / "gale.shot.json") << shot.dump();
    const CommandResult gale = run_tool("bake gale.shot.json -o gale.motion.json", dir);
    EXPECT_EQ(gale.status, 1) << gale.output;
    EXPECT_NE(gale.output.find("/wind/mean_speed"), std::string::npos) << gale.output;
}

// A rig node far off the canvas (a typo, or another picture's rig) is refused at its pointer:
// by the schema beyond a million px (1e308 made region building allocate without end), and by
// render, export and inspect beyond the canvas's own size.
TEST_F(Cli, RigNodesFarOffTheCanvasAreRefused) {
    nlohmann::json rig = example_json("grass", "grass.rig.json");
    rig["nodes"][3]["pos"][0] = 1280 * 3;  // the canvas is 1280 x 720
    write_grass_with_rig("far", rig);
    for (const char* cmd : {"render far.shot.json --rest --frames 1001 -o p.####.exr", "export far.shot.json --rest -o p.glb",
                            "inspect far.shot.json"}) {
        const CommandResult r = run_tool(cmd, dir);
        EXPECT_EQ(r.status, 1) << cmd << ": " << r.output;
        EXPECT_NE(r.output.find("far.rig.json: /nodes/3/pos: node '"), std::string::npos) << r.output;
        EXPECT_NE(r.output.find("is further off the 1280x720 canvas than its own size"), std::string::npos) << r.output;
    }
    rig["nodes"][3]["pos"][0] = 1e308;
    write_grass_with_rig("far", rig);
    const CommandResult r = run_tool("bake far.shot.json -o m.motion.json", dir);
    EXPECT_EQ(r.status, 1) << r.output;
    EXPECT_NE(r.output.find("far.rig.json: /nodes/3/pos/0"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(dir / "p.1001.exr"));
    EXPECT_FALSE(fs::exists(dir / "m.motion.json"));
}

// Bake's lines carry figures a person reads: "12.2x smaller", "walk of 2.08 s", "1 iteration",
// not std::to_string's six decimals ("12.194300x", "0.000000 mm", "1 iterations").
TEST_F(Cli, BakeLinesShowReadableFigures) {
    const std::string ex = std::string(DYNTEX_SOURCE_DIR) + "/pipeline_examples/";
    for (const char* shot : {"grass/grass.shot.json", "person/person_walk.shot.json"}) {
        const CommandResult r = run_tool("--stats bake " + ex + shot + " -o m.motion.json", dir);
        ASSERT_EQ(r.status, 0) << r.output;
        EXPECT_FALSE(std::regex_search(r.output, std::regex(R"([0-9]\.[0-9]{6}[ x])"))) << r.output;
        EXPECT_EQ(r.output.find(" 1 iterations"), std::string::npos) << r.output;
    }
    const CommandResult grass = run_tool("bake " + ex + "grass/grass.shot.json -o m.motion.json", dir);
    EXPECT_NE(grass.output.find("x smaller than per-frame node positions"), std::string::npos) << grass.output;
}

// --set POINTER=VALUE changes the shot for one command, as an edited copy of the file would (a
// wedge of wind seeds without a shot file each), and the motion says what the command line set.
TEST_F(Cli, SetChangesTheShotForOneCommand) {
    const std::string grass = example_path("grass", "grass.shot.json");
    CommandResult r = run_tool("-q bake " + grass + " --set /wind/seed=2 -o set.motion.json", dir);
    ASSERT_EQ(r.status, 0) << r.output;
    nlohmann::json shot = example_shot("grass", "grass.shot.json");
    shot["wind"]["seed"] = 2;
    std::ofstream(dir / "seed2.shot.json") << shot.dump(2);
    r = run_tool("-q bake seed2.shot.json -o file.motion.json", dir);
    ASSERT_EQ(r.status, 0) << r.output;
    r = run_tool("-q bake " + grass + " -o seed1.motion.json", dir);
    ASSERT_EQ(r.status, 0) << r.output;
    // The same motion, byte for byte, as the edited file's; another than seed 1's.
    EXPECT_EQ(bytes("set.motion.json.bin"), bytes("file.motion.json.bin"));
    EXPECT_NE(bytes("set.motion.json.bin"), bytes("seed1.motion.json.bin"));
    nlohmann::json a = nlohmann::json::parse(bytes("set.motion.json")), b = nlohmann::json::parse(bytes("file.motion.json"));
    EXPECT_EQ(a["info"]["set"], nlohmann::json::array({"/wind/seed=2"}));
    EXPECT_FALSE(b["info"].contains("set"));
    // The rest alike but the sidecar's name and the JSON's own size in the compression figures.
    for (nlohmann::json* m : {&a, &b}) {
        (*m)["info"].erase("set");
        (*m)["packed"].erase("file");
        m->erase("compression");
        m->erase("compression_ratio");
    }
    EXPECT_EQ(a, b);

    // Under /rig: the shot's rig file, its group by name. The beams are linear, so half the group's
    // amplitude is half the sway, and the same motion as an edited copy of the rig file gives.
    r = run_tool("-q bake " + grass + " --set /rig/groups/blade/A0=0.04 -o half.motion.json", dir);
    ASSERT_EQ(r.status, 0) << r.output;
    nlohmann::json rig = example_json("grass", "grass.rig.json");
    ASSERT_EQ(rig["groups"][0]["name"], "blade");
    ASSERT_EQ(rig["groups"][0]["A0"], 0.08);
    rig["groups"][0]["A0"] = 0.04;
    std::ofstream(dir / "half.rig.json") << rig.dump(1);
    shot = example_shot("grass", "grass.shot.json");
    shot["rig"] = "half.rig.json";
    std::ofstream(dir / "half.shot.json") << shot.dump(2);
    r = run_tool("-q bake half.shot.json -o half_file.motion.json", dir);
    ASSERT_EQ(r.status, 0) << r.output;
    EXPECT_EQ(bytes("half.motion.json.bin"), bytes("half_file.motion.json.bin"));
    const double full = nlohmann::json::parse(bytes("seed1.motion.json"))["info"]["max_tip_sway"].get<double>();
    const double half = nlohmann::json::parse(bytes("half.motion.json"))["info"]["max_tip_sway"].get<double>();
    EXPECT_NEAR(half / full, 0.5, 1e-6) << half << " vs " << full;

    // inspect shows the changed shot: the name is in every output name.
    r = run_tool("inspect --no-layers --json " + grass + " --set /name=grass_s2 --set /loop/period=5", dir);
    ASSERT_EQ(r.status, 0) << r.output;
    const nlohmann::json info = nlohmann::json::parse(r.output);
    EXPECT_EQ(info["name"], "grass_s2");
    EXPECT_EQ(info["outputs"]["plates"], "plates/grass_s2.####.exr");
    EXPECT_EQ(info["loop"]["frames"], 120);
    EXPECT_EQ(info["set"], nlohmann::json::array({"/name=grass_s2", "/loop/period=5"}));

    // A value the shot cannot take is the command line's error, naming the --set; nothing written.
    const auto before = listing();
    r = run_tool("bake " + grass + " --set /wind/mean_speed=-1 -o bad.motion.json", dir);
    EXPECT_EQ(r.status, 2) << r.output;
    EXPECT_NE(r.output.find("/wind/mean_speed"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("(as set by --set /wind/mean_speed=-1)"), std::string::npos) << r.output;
    r = run_tool("bake " + grass + " --set wind.seed=2 -o bad.motion.json", dir);
    EXPECT_EQ(r.status, 2) << r.output;
    EXPECT_NE(r.output.find("not a JSON pointer"), std::string::npos) << r.output;
    EXPECT_EQ(listing(), before);
    // Only where a shot file is read.
    EXPECT_EQ(run_tool("init x.psd -o x.shot.json --set /name=x", dir).status, 2);
}

// dyntex check: a sequence's missing, damaged, renamed and foreign plates, each named by frame.
TEST_F(Cli, CheckFindsWhatASequenceLacks) {
    const std::string grass = example_path("grass", "grass.shot.json");
    ASSERT_EQ(run_tool("-q bake " + grass + " -o m.motion.json", dir).status, 0);
    CommandResult r = run_tool("-q render " + grass + " --motion m.motion.json --frames 1001-1005 -o C/g.####.exr", dir);
    ASSERT_EQ(r.status, 0) << r.output;
    r = run_tool("check 'C/g.####.exr'", dir);
    EXPECT_EQ(r.status, 0) << r.output;
    EXPECT_NE(r.output.find("5 frames (1001-1005), 5 present"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("all 5 plates present, complete and readable, of one render and one layout"), std::string::npos) << r.output;

    fs::remove(dir / "C/g.1002.exr");
    fs::resize_file(dir / "C/g.1003.exr", fs::file_size(dir / "C/g.1003.exr") / 2);  // a copy cut short
    fs::copy_file(dir / "C/g.1001.exr", dir / "C/g.1004.exr", fs::copy_options::overwrite_existing);
    // A plate of another bake (another render) and one of another codec.
    ASSERT_EQ(run_tool("-q bake " + grass + " --set /wind/seed=2 -o m2.motion.json", dir).status, 0);
    ASSERT_EQ(run_tool("-q render " + grass + " --motion m2.motion.json --frames 1005 -o C/g.####.exr", dir).status, 0);
    ASSERT_EQ(run_tool("-q render " + grass + " --motion m.motion.json --frames 1006 --compression piz -o C/g.####.exr", dir).status, 0);
    r = run_tool("check 'C/g.####.exr' --json", dir);
    EXPECT_EQ(r.status, 1) << r.output;
    const nlohmann::json j = nlohmann::json::parse(r.output.substr(0, r.output.rfind('}') + 1));
    EXPECT_EQ(j["frames"], "1001-1006");
    EXPECT_EQ(j["present"], 5);
    EXPECT_EQ(j["reference"]["frame"], 1001);
    std::map<int, std::string> problems;
    for (const auto& p : j["problems"]) problems[p["frame"].get<int>()] = p["problem"].get<std::string>();
    ASSERT_EQ(problems.size(), 5u) << r.output;
    EXPECT_EQ(problems[1002], "missing");
    EXPECT_EQ(problems[1003].rfind("damaged: ", 0), 0u) << problems[1003];
    // OpenImageIO, reading every part's pixels, agrees on which plate is damaged.
    EXPECT_NE(run_shell("oiiotool -a '" + (dir / "C/g.1003.exr").string() + "' --printstats").status, 0);
    EXPECT_EQ(run_shell("oiiotool -a '" + (dir / "C/g.1001.exr").string() + "' --printstats").status, 0);
    EXPECT_NE(problems[1004].find("says it is frame 1001"), std::string::npos) << problems[1004];
    EXPECT_NE(problems[1005].find("made by another render"), std::string::npos) << problems[1005];
    EXPECT_NE(problems[1006].find("compression piz, not zip"), std::string::npos) << problems[1006];
    // Plates are read in parallel; the report is the same for any thread count.
    EXPECT_EQ(run_tool("-j 1 check 'C/g.####.exr' --json", dir).output, run_tool("-j 3 check 'C/g.####.exr' --json", dir).output);
    // A blurred plate among sharp ones says so (it is another render too).
    ASSERT_EQ(run_tool("-q render " + grass + " --motion m.motion.json --frames 1004 --shutter 90 -o C/g.####.exr", dir).status, 0);
    r = run_tool("check 'C/g.####.exr' --frames 1001,1004", dir);
    EXPECT_EQ(r.status, 1) << r.output;
    EXPECT_NE(r.output.find("frame 1004: its layout is not frame 1001's: blurred by a 90 degree shutter (centred on the frame), 8 samples, not sharp"), std::string::npos) << r.output;
    // The frames a delivery must hold: those past the last on disk are missing too.
    r = run_tool("check 'C/g.####.exr' --frames 1001,1006-1008 --headers-only", dir);
    EXPECT_EQ(r.status, 1) << r.output;
    EXPECT_NE(r.output.find("frame 1007: missing"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("frame 1008: missing"), std::string::npos) << r.output;

    // Every second frame rendered is a sequence at that step, not one with gaps.
    ASSERT_EQ(run_tool("-q render " + grass + " --motion m.motion.json --frames 1001-1005x2 -o D/g.%04d.exr", dir).status, 0);
    r = run_tool("check D/g.%04d.exr", dir);
    EXPECT_EQ(r.status, 0) << r.output;
    EXPECT_NE(r.output.find("3 frames (1001-1005x2)"), std::string::npos) << r.output;

    // Plates another tool wrote, without a colour space or a frame rate in their headers: the
    // layout line says so (it printed ", , 0 fps").
    fs::create_directories(dir / "F");
    for (const char* f : {"1001", "1002"})
        ASSERT_EQ(run_shell("oiiotool --create 64x32 4 -d half -o '" + (dir / "F" / (std::string("o.") + f + ".exr")).string() + "'").status, 0);
    r = run_tool("check 'F/o.####.exr'", dir);
    EXPECT_EQ(r.status, 0) << r.output;
    EXPECT_NE(r.output.find("as frame 1001: 64 x 32, 1 part, zip, no colour space, no frame rate\n"), std::string::npos) << r.output;

    EXPECT_EQ(run_tool("check C/g.exr", dir).status, 2);
    r = run_tool("check 'E/none.####.exr'", dir);
    EXPECT_EQ(r.status, 1) << r.output;
    EXPECT_NE(r.output.find("no plates match"), std::string::npos) << r.output;
}

// `dyntex check SHOT`: the shot's own plates (outputs.plates), and by default the frames of one
// loop of its own motion file, so frames missing past the last on disk are found too.
TEST_F(Cli, CheckAShotChecksItsOwnLoop) {
    const std::string grass = example_path("grass", "grass.shot.json") + " --set /loop/period=0.25";  // 6 frames
    ASSERT_EQ(run_tool("-q bake " + grass, dir).status, 0);
    ASSERT_EQ(run_tool("-q render " + grass + " --frames 1001-1004", dir).status, 0);
    CommandResult r = run_tool("check " + grass + " --headers-only", dir);
    EXPECT_EQ(r.status, 1) << r.output;
    const std::string plates = (dir / "out" / "grass" / "plates" / "grass.####.exr").string();
    EXPECT_NE(r.output.find("checking " + plates + ", one loop of 6 frames from 1001 (" +
                            (dir / "out" / "grass" / "grass.motion.json").string() + ")"),
              std::string::npos)
        << r.output;
    EXPECT_NE(r.output.find("6 frames (1001-1006), 4 present"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("frame 1005: missing"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("frame 1006: missing"), std::string::npos) << r.output;
    // --frames still says which; the rest of the loop rendered, the shot's plates are whole.
    EXPECT_EQ(run_tool("-q check " + grass + " --frames 1001-1004", dir).status, 0);
    ASSERT_EQ(run_tool("-q render " + grass + " --frames 1005,1006", dir).status, 0);
    r = run_tool("check " + grass, dir);
    EXPECT_EQ(r.status, 0) << r.output;
    EXPECT_NE(r.output.find("all 6 plates present, complete and readable"), std::string::npos) << r.output;
    // Another kind of JSON is not a shot; --set changes a shot, so with a pattern it would do nothing.
    r = run_tool("check out/grass/grass.motion.json", dir);
    EXPECT_EQ(r.status, 1) << r.output;
    EXPECT_NE(r.output.find("this is a motion file"), std::string::npos) << r.output;
    r = run_tool("check '" + plates + "' --set /loop/period=0.25", dir);
    EXPECT_EQ(r.status, 2) << r.output;
    EXPECT_NE(r.output.find("--set /loop/period=0.25: changes a shot"), std::string::npos) << r.output;
}

// A walk's length follows its path and speed, not loop.period: inspect plans the walk and says
// how long it is and how many plates it makes, the same as the bake (it printed the 10 s loop).
// A looping cycle on too short a path says how long a path it needs.
TEST_F(Cli, InspectSaysHowLongAWalkIs) {
    const std::string ex = std::string(DYNTEX_SOURCE_DIR) + "/pipeline_examples/person/";
    const CommandResult js = run_tool("inspect --json " + ex + "person_walk.shot.json", dir);
    ASSERT_EQ(js.status, 0) << js.output;
    const auto doc = nlohmann::json::parse(js.output.substr(js.output.find('{')));
    ASSERT_TRUE(doc.contains("walk")) << js.output;
    ASSERT_EQ(run_tool("-q bake " + ex + "person_walk.shot.json -o w.motion.json", dir).status, 0);
    const auto motion = nlohmann::json::parse(std::ifstream(dir / "w.motion.json"));
    EXPECT_DOUBLE_EQ(doc["walk"]["seconds"].get<double>(), motion["period"].get<double>());
    // frames 0..K at k / 24 s, K = ceil(24 x duration): the last shows the end pose
    const long frames = static_cast<long>(std::ceil(motion["period"].get<double>() * 24 - 1e-9)) + 1;
    EXPECT_EQ(doc["walk"]["frames"].get<long>(), frames);
    EXPECT_EQ(doc["walk"]["footsteps"].get<std::size_t>(), motion["info"]["footsteps"].size());
    const CommandResult text = run_tool("inspect " + ex + "person_walk.shot.json", dir);
    char secs[128];
    std::snprintf(secs, sizeof secs, "walk     %.3g s at 24 fps from frame 1001 (%ld frames)", motion["period"].get<double>(),
                  frames);
    EXPECT_NE(text.output.find(secs), std::string::npos) << secs << "\n" << text.output;
    EXPECT_EQ(text.output.find("loop     10 s"), std::string::npos) << text.output;
    // A walk does not loop: plates asked for outside it hold its first or last pose, and say so.
    const long last = 1001 + frames - 1;
    const CommandResult out = run_tool("render " + ex + "person_walk.shot.json --motion w.motion.json --single-part --frames 1000,1001," +
                                           std::to_string(last) + ",5000 -o p.####.exr",
                                       dir);
    ASSERT_EQ(out.status, 0) << out.output;
    EXPECT_NE(out.output.find("note: 2 frames lie outside the walk (frames 1001 to " + std::to_string(last) +
                              ", "),
              std::string::npos)
        << out.output;
    EXPECT_NE(out.output.find(" s): they hold its first or last pose"), std::string::npos) << out.output;
    const CommandResult after = run_tool("render " + ex + "person_walk.shot.json --motion w.motion.json --single-part --frames 5000 -o p.####.exr", dir);
    EXPECT_NE(after.output.find("note: 1 frame lies outside the walk"), std::string::npos) << after.output;
    EXPECT_NE(after.output.find("it holds its last pose"), std::string::npos) << after.output;
    const CommandResult inside = run_tool("render " + ex + "person_walk.shot.json --motion w.motion.json --single-part --frames 1001-1003 -o p.####.exr", dir);
    EXPECT_EQ(inside.output.find("outside the walk"), std::string::npos) << inside.output;

    nlohmann::json shot = example_shot("person", "person_walk.shot.json");
    shot["walk"] = {{"path", {{100, 671}, {1200, 671}}}, {"speed", 1.3}, {"cycle", true}};
    std::ofstream(dir / "short.shot.json") << shot.dump();
    const CommandResult cyc = run_tool("inspect short.shot.json", dir);
    EXPECT_EQ(cyc.status, 1) << cyc.output;
    EXPECT_NE(cyc.output.find("short.shot.json: /walk/path: the path gives 4 steps"), std::string::npos) << cyc.output;
    EXPECT_NE(cyc.output.find("at least 5 steps"), std::string::npos) << cyc.output;
}

// A rig whose bones name a layer the painting lacks (renamed in Photoshop, or a typo) is refused
// by the commands that draw it, naming the layer meant, or listing the painting's layers.
TEST_F(Cli, ARigLayerThePaintingLacksIsNamed) {
    for (const auto& [name, says] : std::vector<std::pair<std::string, std::string>>{
             {"grass_bak", "(did you mean 'grass_back'?)"}, {"trees", "its layers: 'background', 'grass_back', 'grass_front'"}}) {
        nlohmann::json rig = example_json("grass", "grass.rig.json");
        for (auto& b : rig["bones"])
            if (b.value("layer", "") == "grass_back") b["layer"] = name;
        write_grass_with_rig("typo", rig);
        for (const char* cmd : {"inspect typo.shot.json", "render typo.shot.json --rest --frames 1001 -o p.####.exr"}) {
            const CommandResult r = run_tool(cmd, dir);
            EXPECT_EQ(r.status, 1) << cmd << ": " << r.output;
            EXPECT_NE(r.output.find("typo.rig.json: layer '" + name + "': the rig's bones name a layer that"), std::string::npos)
                << r.output;
            EXPECT_NE(r.output.find(says), std::string::npos) << r.output;
        }
        EXPECT_FALSE(fs::exists(dir / "p.1001.exr"));
    }
}

// A preview display or view the OCIO config lacks is the shot's error at its pointer, listing
// what the config has, before any plate is rendered (it failed at frame 1001 with OCIO's
// "Display color space name is unspecified", after writing that plate).
TEST_F(Cli, APreviewDisplayOrViewTheConfigLacksIsTheShotsError) {
    for (const auto& [key, value, says] : std::vector<std::array<std::string, 3>>{
             {"display", "P3", "/colour/display: display 'P3' is not in the OCIO config "},
             {"view", "Filmic", "/colour/view: view 'Filmic' is not a view of display 'sRGB' in the OCIO config "}}) {
        nlohmann::json shot = example_shot("grass", "grass.shot.json");
        shot["colour"][key] = value;
        std::ofstream(dir / "dv.shot.json") << shot.dump();
        const CommandResult r = run_tool("render dv.shot.json --rest --frames 1001 --preview -o p.####.exr", dir);
        EXPECT_EQ(r.status, 1) << r.output;
        EXPECT_NE(r.output.find("dv.shot.json: " + says), std::string::npos) << r.output;
        EXPECT_NE(r.output.find(key == "display" ? "config.ocio (displays: 'sRGB')" : "config.ocio (views: 'Standard', 'Raw')"),
                  std::string::npos)
            << r.output;
        EXPECT_FALSE(fs::exists(dir / "p.1001.exr"));
        // run says so before it bakes.
        const CommandResult ran = run_tool("run dv.shot.json --preview --output-dir out", dir);
        EXPECT_EQ(ran.status, 1) << ran.output;
        EXPECT_NE(ran.output.find("dv.shot.json: " + says), std::string::npos) << ran.output;
        EXPECT_FALSE(fs::exists(dir / "out")) << ran.output;
    }
}

// A view the config has but OCIO cannot apply (its LUT file is missing) was found at the first
// preview, after the first plate was written; it is the shot's error before any frame now.
TEST_F(Cli, APreviewViewOcioCannotApplyIsTheShotsError) {
    std::ifstream in(std::string(DYNTEX_SOURCE_DIR) + "/formats/colour/data/config.ocio");
    std::string cfg((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    auto swap_in = [&](const std::string& from, const std::string& to) {
        const std::size_t at = cfg.find(from);
        ASSERT_NE(at, std::string::npos) << from;
        cfg.replace(at, from.size(), to);
    };
    swap_in("search_path: \"\"", "search_path: luts");
    swap_in("    - !<View> {name: Raw, colorspace: Raw}\n",
            "    - !<View> {name: Raw, colorspace: Raw}\n    - !<View> {name: Graded, colorspace: Graded}\n");
    swap_in("active_views: [Standard, Raw]", "active_views: [Standard, Raw, Graded]");
    cfg += "\n  - !<ColorSpace>\n    name: Graded\n    isdata: false\n"
           "    from_scene_reference: !<FileTransform> {src: missing_grade.cube, interpolation: linear}\n";
    std::ofstream(dir / "graded.ocio") << cfg;
    nlohmann::json shot = example_shot("grass", "grass.shot.json");
    shot["colour"]["view"] = "Graded";
    shot["colour"]["ocio_config"] = (dir / "graded.ocio").string();
    std::ofstream(dir / "graded.shot.json") << shot.dump();
    const CommandResult r = run_tool("render graded.shot.json --rest --frames 1001-1002 --preview -o p.####.exr", dir);
    EXPECT_EQ(r.status, 1) << r.output;
    EXPECT_NE(r.output.find("graded.shot.json: /colour/view: display 'sRGB' / view 'Graded' of the OCIO config "),
              std::string::npos)
        << r.output;
    EXPECT_NE(r.output.find("cannot be applied to 'ACEScg': "), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("missing_grade.cube"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(dir / "p.1001.exr"));
    // Without previews the view is not used, and the plates render.
    EXPECT_EQ(run_tool("-q render graded.shot.json --rest --frames 1001 -o p.####.exr", dir).status, 0);
    EXPECT_TRUE(fs::exists(dir / "p.1001.exr"));
    // run says so before it bakes.
    const CommandResult ran = run_tool("run graded.shot.json --preview --output-dir out", dir);
    EXPECT_EQ(ran.status, 1) << ran.output;
    EXPECT_NE(ran.output.find("graded.shot.json: /colour/view: "), std::string::npos) << ran.output;
    EXPECT_FALSE(fs::exists(dir / "out")) << ran.output;
}

// glTF and USD textures are 8-bit sRGB: a scene-linear EXR layer brighter than white (a sky at
// 4x white) is clipped there, while the plates keep it. export and run say so; an ordinary
// painting (every 8-bit value survives the round trip) gets no such note.
TEST_F(Cli, ExportSaysWhatItsTexturesClip) {
    ASSERT_EQ(std::system(("cd '" + dir.string() +
                           "' && oiiotool --create 64x48 4 --fill:color=2,1,0.5,0.5 0,0,64,48 -d half -o sky.exr && "
                           "oiiotool --create 64x48 4 --fill:color=0.8,0.2,0.1,1 20,10,30,40 -d uint8 -o stem.png")
                              .c_str()),
              0);
    std::ofstream(dir / "layers.json") << R"({"schema": "dyntex.layers", "version": 1, "canvas": [64, 48], "layers": [
        {"name": "sky", "file": "sky.exr"}, {"name": "stem", "file": "stem.png"}]})";
    ASSERT_EQ(run_tool("-q init layers.json -o h.shot.json", dir).status, 0);
    const CommandResult r = run_tool("export h.shot.json --rest -o h.glb", dir);
    ASSERT_EQ(r.status, 0) << r.output;
    EXPECT_NE(r.output.find("layers.json: layer 'sky': 100 % of its painted pixels are brighter than white or outside the "
                            "sRGB gamut (encoded 0 to "),
              std::string::npos)
        << r.output;
    EXPECT_NE(r.output.find("its glTF and USD textures clip them, the EXR plates keep them"), std::string::npos) << r.output;
    EXPECT_EQ(r.output.find("layer 'stem'"), std::string::npos) << r.output;
    const CommandResult ran = run_tool("run h.shot.json --no-plates --output-dir out", dir);
    ASSERT_EQ(ran.status, 0) << ran.output;
    EXPECT_NE(ran.output.find("layer 'sky': 100 % of its painted pixels"), std::string::npos) << ran.output;
    const CommandResult plain = run_tool("export " + example_path("bamboo", "bamboo.shot.json") + " --rest -o b.glb", dir);
    ASSERT_EQ(plain.status, 0) << plain.output;
    EXPECT_EQ(plain.output.find("sRGB gamut"), std::string::npos) << plain.output;
}

// A rig is drawn in its painting's pixels: one for a painting of another size (here the rig
// scaled by 1.9, as if the painting had been shrunk, and by 0.5, as if enlarged) went through
// without a word (every pixel takes its nearest bone, so coverage stays 100 %) and its bones
// moved paint that is not under them. Little of the paint then lies in the bones' regions:
// inspect, rig and render say so; the example's own rig gets no note.
TEST_F(Cli, ARigOfAnotherSizeOfPaintingIsNoted) {
    for (const double k : {1.9, 0.5}) {
        nlohmann::json rig = example_json("grass", "grass.rig.json");
        for (auto& n : rig["nodes"]) n["pos"] = {n["pos"][0].get<double>() * k, n["pos"][1].get<double>() * k};
        write_grass_with_rig("other", rig);
        const CommandResult ins = run_tool("inspect other.shot.json", dir);
        ASSERT_EQ(ins.status, 0) << ins.output;
        EXPECT_NE(ins.output.find("note     " + (dir / "other.rig.json").string() +
                                  ": the rig does not follow the painting: only "),
                  std::string::npos)
            << k << ": " << ins.output;
        EXPECT_NE(ins.output.find("(layers 'grass_back', 'grass_front')"), std::string::npos) << ins.output;
        // Shrunk, most nodes are off the canvas too; enlarged, none is.
        EXPECT_EQ(ins.output.find(" of its " + std::to_string(rig["nodes"].size()) + " nodes lie off the ") != std::string::npos,
                  k > 1)
            << k << ": " << ins.output;
        const CommandResult r = run_tool("render other.shot.json --rest --frames 1001 --single-part -o p.####.exr", dir);
        ASSERT_EQ(r.status, 0) << r.output;
        EXPECT_NE(r.output.find("note: " + (dir / "other.rig.json").string() + ": the rig does not follow"), std::string::npos)
            << r.output;
        const CommandResult rg = run_tool("rig other.shot.json", dir);
        EXPECT_NE(rg.output.find("the rig does not follow the painting"), std::string::npos) << rg.output;
    }
    for (const char* ex : {"grass", "bamboo", "person"}) {
        const CommandResult own = run_tool("inspect " + example_path(ex, std::string(ex) + ".shot.json"), dir);
        ASSERT_EQ(own.status, 0) << own.output;
        EXPECT_EQ(own.output.find("does not follow"), std::string::npos) << own.output;
    }
}

// Drop-frame time code for NTSC deliveries: the shot's outputs.drop_frame or render --drop-frame,
// at 29.97 or 59.94 fps only (elsewhere the shot's error at its pointer, or a usage error); a
// plate made non-drop is not kept by --skip-existing for a drop-frame render.
TEST_F(Cli, DropFrameTimeCodeAt2997) {
    nlohmann::json shot = example_shot("grass", "grass.shot.json");
    shot["outputs"]["drop_frame"] = true;
    std::ofstream(dir / "df24.shot.json") << shot.dump();
    const CommandResult bad = run_tool("render df24.shot.json --rest --frames 1800 -o p.####.exr", dir);
    EXPECT_EQ(bad.status, 1) << bad.output;
    EXPECT_NE(bad.output.find("df24.shot.json: /outputs/drop_frame: drop-frame time code exists at 29.97 and 59.94 fps"),
              std::string::npos)
        << bad.output;
    shot["loop"]["fps"] = 29.97;
    shot["loop"]["period"] = 1001.0 / 30000 * 300;  // a whole 300 frames
    shot["outputs"].erase("drop_frame");
    std::ofstream(dir / "ntsc.shot.json") << shot.dump();
    EXPECT_EQ(run_tool("render " + example_path("grass", "grass.shot.json") + " --rest --frames 1 --drop-frame -o q.####.exr", dir).status, 2);
    // run says so before it bakes, and writes nothing.
    EXPECT_EQ(run_tool("run " + example_path("grass", "grass.shot.json") + " --drop-frame --output-dir out", dir).status, 2);
    EXPECT_FALSE(fs::exists(dir / "out"));
    ASSERT_EQ(run_tool("-q render ntsc.shot.json --rest --single-part --frames 1800 -o p.####.exr", dir).status, 0);
    // OpenEXR's own exrheader reads the time code.
    auto exrheader = [&](const std::string& file) { return run_shell("exrheader '" + (dir / file).string() + "'").output; };
    const std::string ndf = exrheader("p.1800.exr");
    EXPECT_NE(ndf.find("time 00:01:00:00"), std::string::npos) << ndf;
    EXPECT_NE(ndf.find("drop frame 0"), std::string::npos) << ndf;
    shot["outputs"]["drop_frame"] = true;
    std::ofstream(dir / "ntsc_df.shot.json") << shot.dump();
    const CommandResult ins = run_tool("inspect --json ntsc_df.shot.json", dir);
    ASSERT_EQ(ins.status, 0) << ins.output;
    EXPECT_EQ(nlohmann::json::parse(ins.output.substr(ins.output.find('{')))["outputs"]["drop_frame"], true) << ins.output;
    const CommandResult again = run_tool("render ntsc.shot.json --rest --single-part --frames 1800 --drop-frame --skip-existing -o p.####.exr", dir);
    ASSERT_EQ(again.status, 0) << again.output;
    EXPECT_NE(again.output.find("1 plate was made from other inputs or options"), std::string::npos) << again.output;
    const std::string df = exrheader("p.1800.exr");
    EXPECT_NE(df.find("time 00:01:00:02"), std::string::npos) << df;
    EXPECT_NE(df.find("drop frame 1"), std::string::npos) << df;
}

// An export that cannot finish (here: no file may grow past 40 KB, and a grass texture is 69 KB)
// fails naming the file and leaves none of its files: the textures it did write are not left
// beside a .usda or .gltf that was never written.
TEST_F(Cli, AnExportThatCannotFinishLeavesNoFiles) {
    const std::string shot = example_path("grass", "grass.shot.json");
    for (const char* out : {"g.usda", "g.gltf"}) {
        const CommandResult r = run_shell("cd '" + dir.string() + "' && trap '' XFSZ && ulimit -f 80 && '" +
                                          std::string(DYNTEX_TOOL) + "' -q export '" + shot + "' --rest -o out/" + out);
        EXPECT_EQ(r.status, 1) << out << ": " << r.output;
        EXPECT_NE(r.output.find("out/g_grass_back.png: write failed: File too large"), std::string::npos) << r.output;
        EXPECT_TRUE(fs::is_directory(dir / "out"));
        EXPECT_EQ(listing(), std::vector<std::string>{(dir / "out").string()}) << out;
    }
    // Without the limit, the same export writes them all, and clears what an export killed
    // half way left (its private folder, named after a process that is gone).
    const std::string dead_pid = run_shell("sh -c 'echo $$'").output;
    const fs::path left = dir / "out" / (".g.tmp-" + dead_pid.substr(0, dead_pid.find('\n')) + "-0.usda");
    fs::create_directories(left);
    std::ofstream(left / "g_grass_back.png") << "half";
    const CommandResult ok = run_tool("export '" + shot + "' --rest -o out/g.usda", dir);
    ASSERT_EQ(ok.status, 0) << ok.output;
    EXPECT_NE(ok.output.find("export: removed 1 temporary an interrupted export left"), std::string::npos) << ok.output;
    EXPECT_FALSE(fs::exists(left));
    EXPECT_TRUE(fs::exists(dir / "out" / "g.usda"));
    EXPECT_TRUE(fs::exists(dir / "out" / "g_grass_back.png"));
}

// Output kinds go by the extension whatever its case (export refused X.GLB, which the glTF writer
// and USD both take); an unknown one is still a usage error.
TEST_F(Cli, ExportExtensionsInAnyCase) {
    const std::string shot = std::string(DYNTEX_SOURCE_DIR) + "/pipeline_examples/grass/grass.shot.json";
    for (const char* out : {"X.GLB", "Y.USDA"}) {
        const CommandResult r = run_tool("-q export " + shot + " --rest -o " + out, dir);
        EXPECT_EQ(r.status, 0) << out << ": " << r.output;
        EXPECT_TRUE(fs::exists(dir / out)) << out;
    }
    std::ifstream glb(dir / "X.GLB", std::ios::binary);
    char magic[4] = {};
    glb.read(magic, 4);
    EXPECT_EQ(std::string(magic, 4), "glTF");  // binary glTF, as for .glb
    EXPECT_EQ(run_tool("-q export " + shot + " --rest -o Z.FBX", dir).status, 2);
}

// The time left is said once the pace is known: not from the first frames, which carry the
// start-up and, rendered side by side, finish together (from frame 1 it said 6 min 38 s for a
// 2 min 17 s render), but from a twentieth of the frames and at least 3.
TEST_F(Cli, ProgressSaysTheTimeLeftOnceThePaceIsKnown) {
    const std::string grass = example_path("grass", "grass.shot.json");
    const CommandResult r = run_tool("-j 2 render " + grass + " --rest --single-part --frames 1001-1004 -o r.####.exr", dir);
    ASSERT_EQ(r.status, 0) << r.output;
    EXPECT_NE(r.output.find("render 1/4\n"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("render 2/4\n"), std::string::npos) << r.output;
    const std::size_t third = r.output.find("render 3/4, ");
    ASSERT_NE(third, std::string::npos) << r.output;
    EXPECT_NE(r.output.substr(third, r.output.find('\n', third) - third).find(" left"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("render 4/4\n"), std::string::npos) << r.output;
}

// run exports from the bake in memory; export reads the motion file run wrote. The two must give
// the same bytes: the motion in memory is the motion of its file (signs of zero included).
TEST_F(Cli, RunsExportsAreTheExportsOfItsMotionFile) {
    const std::string grass = example_path("grass", "grass.shot.json");
    const std::string set = short_grass_loop();
    CommandResult r = run_tool("-q run " + grass + set + " --no-plates", dir);
    ASSERT_EQ(r.status, 0) << r.output;
    const fs::path motion = dir / "out" / "grass.motion.json";
    ASSERT_TRUE(fs::exists(motion));
    fs::create_directories(dir / "again");
    for (const char* file : {"grass.glb", "grass.usda"}) {
        r = run_tool("-q export " + grass + set + " --motion " + motion.string() + " -o " + (dir / "again" / file).string(), dir);
        ASSERT_EQ(r.status, 0) << r.output;
        const std::string a = bytes(fs::path("out") / file);
        EXPECT_FALSE(a.empty()) << file;
        EXPECT_TRUE(a == bytes(fs::path("again") / file)) << file;
    }
}

// `run` renders from the bake in memory, and `render` from the motion file run wrote: the two
// are the same motion, so a `render --skip-existing` after a `run` keeps every plate. (Some of a
// bake's rounded coefficients are -0, which the packed file reads back as +0; the render key
// once hashed their bits, and every plate of a run was rendered again.)
TEST_F(Cli, RenderAfterRunKeepsRunsPlates) {
    const std::string grass = example_path("grass", "grass.shot.json");
    const std::string set = short_grass_loop();
    CommandResult r = run_tool("-q run " + grass + set + " --no-gltf --no-usd", dir);
    ASSERT_EQ(r.status, 0) << r.output;
    ASSERT_TRUE(fs::exists(dir / "out" / "plates" / "grass.1012.exr"));
    r = run_tool("render " + grass + set + " --skip-existing --dry-run", dir);
    ASSERT_EQ(r.status, 0) << r.output;
    EXPECT_NE(r.output.find("would render 0 frames of 12"), std::string::npos) << r.output;
}
