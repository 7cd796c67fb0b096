// Shot and rig loading: a good shot fills ShotData; a bad one names the file, the JSON pointer and
// the problem (issue 2, "Done when").
#include <gtest/gtest.h>

#include <map>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "dyntex/formats/motion_json.hpp"
#include "dyntex/formats/shot_json.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

class ShotFile : public ::testing::Test {
protected:
    fs::path dir;
    void SetUp() override {
        dir = fs::temp_directory_path() / ("dyntex_shot_test_" + std::to_string(::getpid()) + "_" +
                                           ::testing::UnitTest::GetInstance()->current_test_info()->name());
        fs::remove_all(dir);
        fs::create_directories(dir);
        std::ofstream(dir / "art.psd") << "not read by the loader";
    }
    void TearDown() override { fs::remove_all(dir); }

    static json good() {
        return json::parse(R"({
          "schema": "dyntex.shot", "version": 1, "name": "t",
          "layers": {"psd": "art.psd"},
          "scale": {"pixels_per_metre": 250},
          "rig": {"nodes": [{"pos": [10, 100], "fixed": true}, {"pos": [10, 50]}, {"pos": [30, 20]}],
                  "bones": [{"name": "a", "from": 0, "to": 1, "group": "g", "layer": "stem"},
                            {"name": "b", "from": 1, "to": 2, "group": "g", "layer": "stem"}],
                  "groups": [{"name": "g", "f0": 1.5, "tau0": 2, "A0": 0.05, "representative": "b"}]},
          "wind": {"type": "harmonic", "mean_speed": 2, "harmonics": [{"k": 2, "amplitude": 0.5}]},
          "loop": {"period": 4, "fps": 25, "start_frame": 1}
        })");
    }
    std::string write(const json& j, const std::string& name = "t.shot.json") {
        std::ofstream(dir / name) << j.dump(2);
        return (dir / name).string();
    }
};

}  // namespace

TEST_F(ShotFile, GoodShotLoads) {
    auto shot = dyntex::load_shot(write(good()));
    ASSERT_TRUE(shot) << shot.error().to_string();
    EXPECT_EQ(shot->name, "t");
    EXPECT_EQ(shot->layers_path, (dir / "art.psd").lexically_normal().string());
    EXPECT_DOUBLE_EQ(shot->pixels_per_metre, 250);
    EXPECT_EQ(shot->rig.bones.size(), 2u);
    EXPECT_EQ(shot->rig.layer_names, std::vector<std::string>{"stem"});
    ASSERT_TRUE(shot->rig.groups[0].representative_bone);
    EXPECT_EQ(*shot->rig.groups[0].representative_bone, 1);
    EXPECT_EQ(shot->wind.kind, dyntex::WindKind::Harmonic);
    ASSERT_EQ(shot->wind.harmonics.size(), 1u);
    EXPECT_EQ(shot->wind.harmonics[0].k, 2);
    EXPECT_DOUBLE_EQ(shot->period, 4);
    EXPECT_EQ(shot->start_frame, 1);
    EXPECT_EQ(shot->outputs.overscan, 0);
    EXPECT_EQ(shot->outputs.dwa_level, 45);  // OpenEXR's default level
    json j = good();
    j["outputs"] = {{"overscan", 48}, {"compression", "dwab"}, {"dwa_level", 90}, {"aces_container", true},
                    {"metadata", {{"studio:shot", "sq010"}}}};
    auto wider = dyntex::load_shot(write(j, "o.shot.json"));
    ASSERT_TRUE(wider) << wider.error().to_string();
    EXPECT_EQ(wider->outputs.overscan, 48);
    EXPECT_EQ(wider->outputs.compression, "dwab");
    EXPECT_EQ(wider->outputs.dwa_level, 90);
    EXPECT_TRUE(wider->outputs.aces_container);
    EXPECT_EQ(wider->outputs.metadata, (std::map<std::string, std::string>{{"studio:shot", "sq010"}}));
    // A name an EXR header cannot hold short (or a value not a string) is the schema's error there.
    for (const json& bad : {json{{"has space", "x"}}, json{{"a_name_longer_than_thirty_one_chars", "x"}}, json{{"n", 3}}}) {
        json k = good();
        k["outputs"] = {{"metadata", bad}};
        auto wrong = dyntex::load_shot(write(k, "m.shot.json"));
        ASSERT_FALSE(wrong) << bad.dump();
        EXPECT_EQ(wrong.error().where.rfind("/outputs/metadata", 0), 0u) << wrong.error().to_string();
        if (bad.begin().value().is_string()) {
            EXPECT_NE(wrong.error().message.find("the name '" + bad.begin().key() + "' is not one this field takes"),
                      std::string::npos)
                << wrong.error().message;
        }
    }
    EXPECT_FALSE(shot->outputs.aces_container);
    // Cryptomatte: true is the specification's 6 ranks, a number that many; 17 ranks or text are
    // the schema's error at the field.
    EXPECT_EQ(shot->outputs.cryptomatte, 0);
    for (const auto& [given, ranks] : std::vector<std::pair<json, int>>{{true, 6}, {false, 0}, {4, 4}}) {
        json k = good();
        k["outputs"] = {{"cryptomatte", given}};
        auto c = dyntex::load_shot(write(k, "c.shot.json"));
        ASSERT_TRUE(c) << c.error().to_string();
        EXPECT_EQ(c->outputs.cryptomatte, ranks) << given.dump();
    }
    // {name} in outputs.directory too; any other {token} is refused where it is, not written
    // into every file name.
    {
        json k = good();
        k["outputs"] = {{"directory", "renders/{name}"}, {"plates", "p/{name}_bg.####.exr"}};
        auto named = dyntex::load_shot(write(k, "n.shot.json"));
        ASSERT_TRUE(named) << named.error().to_string();
        EXPECT_EQ(std::filesystem::path(named->outputs.directory).filename().string(), named->name);
        for (const auto& [key, value] : std::vector<std::pair<std::string, std::string>>{
                 {"plates", "p/{nmae}.####.exr"}, {"directory", "out/{shot}"}, {"motion", "{name.motion.json"}}) {
            json t = good();
            t["outputs"] = {{key, value}};
            auto wrong = dyntex::load_shot(write(t, "t.shot.json"));
            ASSERT_FALSE(wrong) << value;
            EXPECT_EQ(wrong.error().where, "/outputs/" + key) << wrong.error().to_string();
            EXPECT_NE(wrong.error().message.find("not a token output names take"), std::string::npos) << wrong.error().message;
        }
    }
    for (const json& bad : {json(17), json("yes"), json(-1)}) {
        json k = good();
        k["outputs"] = {{"cryptomatte", bad}};
        auto wrong = dyntex::load_shot(write(k, "c.shot.json"));
        ASSERT_FALSE(wrong) << bad.dump();
        EXPECT_EQ(wrong.error().where, "/outputs/cryptomatte") << wrong.error().to_string();
    }
}

// A shot's name names its outputs and their folder (out/<name>/): one that leaves the folder
// (".."), hides the outputs (".x") or reads as a shell option ("-x") is the schema's error at
// /name; without a name, a file name that cannot be one is refused with the name to add, not
// used (".shot.json" wrote out/plates/.1001.exr, "..shot.json" ran into out/ itself).
TEST_F(ShotFile, TheShotsNameCannotLeaveOrHideItsOutputs) {
    for (const char* bad : {"..", ".", ".x", "-x", "a/b", "a b", ""}) {
        json k = good();
        k["name"] = bad;
        auto wrong = dyntex::load_shot(write(k));
        ASSERT_FALSE(wrong) << bad;
        EXPECT_EQ(wrong.error().where, "/name") << wrong.error().to_string();
        EXPECT_FALSE(dyntex::is_shot_name(bad)) << bad;
    }
    for (const char* ok : {"sh010", "_x", "a.b-c_2", "9lives"}) {
        json k = good();
        k["name"] = ok;
        auto fine = dyntex::load_shot(write(k));
        ASSERT_TRUE(fine) << fine.error().to_string();
        EXPECT_EQ(fine->name, ok);
        EXPECT_TRUE(dyntex::is_shot_name(ok)) << ok;
    }
    json unnamed = good();
    unnamed.erase("name");
    auto from_file = dyntex::load_shot(write(unnamed, "sq010_sh020.shot.json"));
    ASSERT_TRUE(from_file) << from_file.error().to_string();
    EXPECT_EQ(from_file->name, "sq010_sh020");
    for (const auto& [file, fix] : std::vector<std::pair<std::string, std::string>>{
             {"my shot.shot.json", "add \"name\": \"my_shot\""}, {"-x.shot.json", "add \"name\": \"x\""},
             {"..shot.json", "add a \"name\""}, {".shot.json", "its file name gives none: add a \"name\""}}) {
        auto wrong = dyntex::load_shot(write(unnamed, file));
        ASSERT_FALSE(wrong) << file;
        EXPECT_EQ(wrong.error().where, "/name") << wrong.error().to_string();
        EXPECT_EQ(wrong.error().file, (dir / file).string());
        EXPECT_NE(wrong.error().message.find(fix), std::string::npos) << wrong.error().message;
    }
    EXPECT_EQ(dyntex::shot_name_from("my shot"), "my_shot");
    EXPECT_EQ(dyntex::shot_name_from(".-x"), "x");
    EXPECT_EQ(dyntex::shot_name_from("b\xc3\xa4r"), "b__r");  // UTF-8 \u00e4: a '_' a byte
    EXPECT_EQ(dyntex::shot_name_from(".."), "");
    EXPECT_TRUE(dyntex::is_shot_name(dyntex::shot_name_from("my shot")));
}

// One of dyntex's files given in another's place (a motion file as the shot, a shot as the
// motion, the painting as a shot) says what it is, not which of its keys are unknown here or
// where its bytes stop being JSON.
TEST_F(ShotFile, AnotherKindOfFileSaysWhatItIs) {
    struct Case { json doc; std::string kind; };
    for (const auto& [doc, kind] : std::vector<Case>{
             {{{"schema", "dyntex.motion"}, {"version", 1}, {"channels", json::array()}}, "a motion file (\"dyntex.motion\")"},
             {{{"schema", "dyntex.rig"}, {"version", 1}, {"nodes", json::array()}}, "a rig file (\"dyntex.rig\")"},
             {{{"schema", "dyntex.layers"}, {"version", 1}}, "a layers manifest (\"dyntex.layers\")"}}) {
        auto wrong = dyntex::load_shot(write(doc, "x.shot.json"));
        ASSERT_FALSE(wrong) << kind;
        EXPECT_EQ(wrong.error().where, "/schema");
        EXPECT_EQ(wrong.error().message, "this is " + kind + ", where a shot is expected");
    }
    // The other way round: a shot where a motion file or a rig file is expected.
    const std::string shot = write(good());
    auto as_motion = dyntex::read_motion(shot);
    ASSERT_FALSE(as_motion);
    EXPECT_EQ(as_motion.error().to_string(), shot + ": /schema: this is a shot (\"dyntex.shot\"), where a motion file is expected");
    auto as_rig = dyntex::load_rig(shot);
    ASSERT_FALSE(as_rig);
    EXPECT_EQ(as_rig.error().message, "this is a shot (\"dyntex.shot\"), where a rig file is expected");
    // Files that are not JSON at all, by their first bytes.
    for (const auto& [bytes, what] : std::vector<std::pair<std::string, std::string>>{
             {std::string("8BPS\0\1", 6), "is a Photoshop document, not a JSON file: dyntex init PAINTING.psd -o X.shot.json makes"},
             {std::string("DTXQ\1\0\0\0", 8), "is a motion file's packed coefficients, not a JSON file: give the .motion.json"},
             {std::string("\x76\x2f\x31\x01\2\0\0\0", 8), "is an OpenEXR image, not a JSON file"}}) {
        std::ofstream(dir / "odd.json", std::ios::binary) << bytes;
        auto r = dyntex::load_shot((dir / "odd.json").string());
        ASSERT_FALSE(r) << what;
        EXPECT_EQ(r.error().where, "");
        EXPECT_EQ(r.error().message.rfind(what, 0), 0u) << r.error().message;
    }
    // Anything else keeps the parser's line and column.
    std::ofstream(dir / "odd.json") << "{\n  \"schema\": dyntex\n}";
    auto r = dyntex::load_shot((dir / "odd.json").string());
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().where, "line 2, column 13");
}

TEST_F(ShotFile, MisspeltKeyNamesPointerAndSuggestion) {
    json j = good();
    j["wind"].erase("mean_speed");
    j["wind"]["mean_sped"] = 2;
    const std::string path = write(j);
    auto shot = dyntex::load_shot(path);
    ASSERT_FALSE(shot);
    EXPECT_EQ(shot.error().file, path);
    EXPECT_EQ(shot.error().where, "/wind/mean_sped");
    EXPECT_NE(shot.error().message.find("did you mean 'mean_speed'"), std::string::npos) << shot.error().message;
    EXPECT_EQ(shot.error().exit_code, 1);
}

TEST_F(ShotFile, WrongTypeNamesPointer) {
    json j = good();
    j["loop"]["fps"] = "24";
    auto shot = dyntex::load_shot(write(j));
    ASSERT_FALSE(shot);
    EXPECT_EQ(shot.error().where, "/loop/fps");
    EXPECT_NE(shot.error().message.find("string"), std::string::npos) << shot.error().message;
}

TEST_F(ShotFile, OutOfRangeValueNamesPointer) {
    json j = good();
    j["rig"]["groups"][0]["f0"] = -1;
    auto shot = dyntex::load_shot(write(j));
    ASSERT_FALSE(shot);
    EXPECT_EQ(shot.error().where, "/rig/groups/0/f0");
    // Values far past any physical range overflowed the solve to NaN, hung or ran out of memory
    // (a mistyped exponent); the schemas bound them, and the error is at the value's place.
    const std::vector<std::pair<std::string, double>> wild = {
        {"/rig/groups/0/f0", 1e300}, {"/rig/groups/0/f0", 1e-300}, {"/rig/groups/0/tau0", 1e300},
        {"/rig/groups/0/A0", 1e300}, {"/wind/turbulence", 1e300}, {"/wind/spectrum/max_hz", 1e15},
        {"/solver/error_px", 1e300}, {"/walk/clearance", 1e300}, {"/walk/mass", 1e300},
        {"/walk/mass", 1e-300}, {"/walk/step_width", 1e15}, {"/outputs/overscan", -8}, {"/outputs/overscan", 1e6},
        {"/outputs/dwa_level", 0}, {"/outputs/dwa_level", 1e9},
        {"/loop/start_frame", 2147483640}};  // its loop's frame numbers wrapped past INT_MAX to negative
    for (const auto& [pointer, value] : wild) {
        json k = good();
        if (pointer.rfind("/walk/", 0) == 0) k["walk"] = {{"path", {{0, 0}, {100, 0}}}};
        k[json::json_pointer(pointer)] = value;
        auto wrong = dyntex::load_shot(write(k));
        ASSERT_FALSE(wrong) << pointer;
        EXPECT_EQ(wrong.error().where, pointer);
        EXPECT_NE(wrong.error().message.find("Expected number"), std::string::npos) << wrong.error().message;
    }
}

TEST_F(ShotFile, MissingLayerFileNamesPointer) {
    json j = good();
    j["layers"]["psd"] = "nowhere.psd";
    auto shot = dyntex::load_shot(write(j));
    ASSERT_FALSE(shot);
    EXPECT_EQ(shot.error().where, "/layers/psd");
    EXPECT_NE(shot.error().message.find("file not found"), std::string::npos);
}

TEST_F(ShotFile, BadNodeIndexAndUnknownGroup) {
    json j = good();
    j["rig"]["bones"][1]["to"] = 7;
    auto shot = dyntex::load_shot(write(j));
    ASSERT_FALSE(shot);
    EXPECT_EQ(shot.error().where, "/rig/bones/1/to");
    j = good();
    j["rig"]["bones"][0]["group"] = "nope";
    shot = dyntex::load_shot(write(j));
    ASSERT_FALSE(shot);
    EXPECT_EQ(shot.error().where, "/rig/bones/0/group");
}

TEST_F(ShotFile, TwoBonesIntoOneNodeIsRejected) {
    json j = good();
    j["rig"]["bones"].push_back({{"from", 0}, {"to", 2}, {"layer", "stem"}});
    auto shot = dyntex::load_shot(write(j));
    ASSERT_FALSE(shot);
    EXPECT_EQ(shot.error().where, "/rig/bones");
}

TEST_F(ShotFile, SyntaxErrorNamesLine) {
    std::ofstream(dir / "broken.shot.json") << "{\n  \"layers\": {\"psd\": \"art.psd\"},\n  \"rig\": [\n";
    auto shot = dyntex::load_shot((dir / "broken.shot.json").string());
    ASSERT_FALSE(shot);
    EXPECT_NE(shot.error().where.find("line"), std::string::npos);
}

TEST_F(ShotFile, RigFileRoundTrips) {
    auto shot = dyntex::load_shot(write(good()));
    ASSERT_TRUE(shot);
    const std::string rig_path = (dir / "out.rig.json").string();
    ASSERT_TRUE(dyntex::write_rig(rig_path, shot->rig).is_ok());
    auto rig = dyntex::load_rig(rig_path);
    ASSERT_TRUE(rig) << rig.error().to_string();
    ASSERT_EQ(rig->nodes.size(), shot->rig.nodes.size());
    for (std::size_t i = 0; i < rig->nodes.size(); ++i) EXPECT_EQ(rig->nodes[i].pos, shot->rig.nodes[i].pos);
    EXPECT_EQ(rig->bone_order, shot->rig.bone_order);
    EXPECT_EQ(rig->groups[0].representative_bone, shot->rig.groups[0].representative_bone);
}

// --set POINTER=VALUE (the tool's shot overrides): the value means what it would mean in the file.
TEST_F(ShotFile, SetChangesAValueAsTheFileWould) {
    std::ofstream(dir / "other.psd") << "not read by the loader";
    std::vector<dyntex::ShotOverride> set;
    for (const char* t : {"/wind/mean_speed=3.5", "/name=sh020", "/loop/fps=24", "/outputs/overscan=16",
                          "/layers/psd=other.psd", "/wind/harmonics/0/amplitude=0.25"}) {
        auto o = dyntex::parse_shot_override(t);
        ASSERT_TRUE(o) << o.error().to_string();
        set.push_back(*o);
    }
    EXPECT_EQ(set[1].value, json("sh020"));  // not JSON: the text itself
    EXPECT_EQ(set[0].value, json(3.5));
    auto shot = dyntex::load_shot(write(good()), set);
    ASSERT_TRUE(shot) << shot.error().to_string();

    json edited = good();
    edited["wind"]["mean_speed"] = 3.5;
    edited["name"] = "sh020";
    edited["loop"]["fps"] = 24;
    edited["outputs"] = {{"overscan", 16}};
    edited["layers"]["psd"] = "other.psd";
    edited["wind"]["harmonics"][0]["amplitude"] = 0.25;
    auto file = dyntex::load_shot(write(edited, "edited.shot.json"));
    ASSERT_TRUE(file) << file.error().to_string();
    EXPECT_EQ(shot->name, "sh020");
    EXPECT_EQ(shot->name, file->name);
    EXPECT_EQ(shot->wind.mean_speed, file->wind.mean_speed);
    EXPECT_EQ(shot->wind.mean_speed, 3.5);
    ASSERT_EQ(shot->wind.harmonics.size(), 1u);
    EXPECT_EQ(shot->wind.harmonics[0].amplitude, 0.25);
    EXPECT_EQ(shot->fps, 24);
    EXPECT_EQ(shot->outputs.overscan, 16);
    EXPECT_EQ(shot->outputs.overscan, file->outputs.overscan);
    EXPECT_EQ(shot->layers_path, (dir / "other.psd").lexically_normal().string());  // beside the shot, as in the file
    EXPECT_EQ(shot->outputs.directory, file->outputs.directory);
    EXPECT_EQ(shot->overrides, (std::vector<std::string>{"/wind/mean_speed=3.5", "/name=sh020", "/loop/fps=24",
                                                          "/outputs/overscan=16", "/layers/psd=other.psd",
                                                          "/wind/harmonics/0/amplitude=0.25"}));
    EXPECT_TRUE(file->overrides.empty());
    // In order: the last of two wins.
    auto twice = dyntex::load_shot(write(good()), {*dyntex::parse_shot_override("/loop/fps=30"),
                                                   *dyntex::parse_shot_override("/loop/fps=50")});
    ASSERT_TRUE(twice) << twice.error().to_string();
    EXPECT_EQ(twice->fps, 50);
}

TEST_F(ShotFile, SetProblemsNameTheSetAndAreUsageErrors) {
    const std::string path = write(good());
    auto load = [&](const std::string& t) {
        auto o = dyntex::parse_shot_override(t);
        EXPECT_TRUE(o) << t;
        return dyntex::load_shot(path, {*o});
    };
    // A value the schema refuses.
    auto r = load("/loop/fps=-3");
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().file, path);
    EXPECT_EQ(r.error().where, "/loop/fps");
    EXPECT_NE(r.error().message.find("(as set by --set /loop/fps=-3)"), std::string::npos) << r.error().message;
    EXPECT_EQ(r.error().exit_code, 2);
    // A misspelt key: the object the --set added, with the schema's suggestion.
    r = load("/wnid/seed=2");
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().where, "/wnid");
    EXPECT_NE(r.error().message.find("did you mean 'wind'"), std::string::npos) << r.error().message;
    EXPECT_NE(r.error().message.find("--set /wnid/seed=2"), std::string::npos) << r.error().message;
    EXPECT_EQ(r.error().exit_code, 2);
    // Inside a string: nothing to set.
    r = load("/name/x=1");
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().where, "/name");
    EXPECT_NE(r.error().message.find("string"), std::string::npos) << r.error().message;
    EXPECT_EQ(r.error().exit_code, 2);
    // An array's item by name.
    r = load("/rig/bones/first/name=z");
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().where, "/rig/bones");
    EXPECT_NE(r.error().message.find("index"), std::string::npos) << r.error().message;
    EXPECT_EQ(r.error().exit_code, 2);

    // Malformed: a usage error naming the option.
    for (const char* bad : {"wind/seed=2", "/wind/seed", "/a~2=1", "=3"}) {
        auto o = dyntex::parse_shot_override(bad, "--set");
        ASSERT_FALSE(o) << bad;
        EXPECT_EQ(o.error().where, "--set");
        EXPECT_EQ(o.error().exit_code, 2);
        EXPECT_NE(o.error().message.find(bad), std::string::npos) << o.error().message;
    }

    // A problem elsewhere in the file stays the file's.
    json j = good();
    j["loop"]["fps"] = -1;
    auto elsewhere = dyntex::load_shot(write(j, "bad.shot.json"), {*dyntex::parse_shot_override("/name=ok")});
    ASSERT_FALSE(elsewhere);
    EXPECT_EQ(elsewhere.error().where, "/loop/fps");
    EXPECT_EQ(elsewhere.error().message.find("--set"), std::string::npos) << elsewhere.error().message;
    EXPECT_EQ(elsewhere.error().exit_code, 1);
}

// Under /rig, a shot's rig file: the values of that file change (it stays as it is on disk); an
// array's item may be named by its "name".
TEST_F(ShotFile, SetReachesTheRigFileAndNamedItems) {
    json j = good();
    std::ofstream(dir / "t.rig.json") << j["rig"].dump(2);
    const std::string rig_path = (dir / "t.rig.json").string();
    j["rig"] = "t.rig.json";
    const std::string path = write(j);
    auto set = [](std::initializer_list<const char*> texts) {
        std::vector<dyntex::ShotOverride> out;
        for (const char* t : texts) out.push_back(*dyntex::parse_shot_override(t));
        return out;
    };
    auto shot = dyntex::load_shot(path, set({"/rig/groups/g/A0=0.125", "/rig/groups/0/f0=2.5", "/wind/mean_speed=4"}));
    ASSERT_TRUE(shot) << shot.error().to_string();
    ASSERT_EQ(shot->rig.groups.size(), 1u);
    EXPECT_EQ(shot->rig.groups[0].A0, 0.125);
    EXPECT_EQ(shot->rig.groups[0].f0_hz, 2.5);
    EXPECT_EQ(shot->wind.mean_speed, 4);
    auto on_disk = dyntex::load_rig(rig_path);
    ASSERT_TRUE(on_disk) << on_disk.error().to_string();
    EXPECT_EQ(on_disk->groups[0].A0, 0.05);

    // The rig file's problem, at its own pointer, blamed on the --set.
    auto bad = dyntex::load_shot(path, set({"/rig/groups/g/A0=-1"}));
    ASSERT_FALSE(bad);
    EXPECT_EQ(bad.error().file, rig_path);
    EXPECT_EQ(bad.error().where, "/groups/0/A0");
    EXPECT_NE(bad.error().message.find("(as set by --set /rig/groups/g/A0=-1)"), std::string::npos) << bad.error().message;
    EXPECT_EQ(bad.error().exit_code, 2);
    // A name no item has: the names there are.
    bad = dyntex::load_shot(path, set({"/rig/groups/leaves/A0=0.1"}));
    ASSERT_FALSE(bad);
    EXPECT_EQ(bad.error().file, rig_path);
    EXPECT_EQ(bad.error().where, "/groups");
    EXPECT_NE(bad.error().message.find("by name: g"), std::string::npos) << bad.error().message;
    EXPECT_EQ(bad.error().exit_code, 2);

    // An inline rig is the shot's own: named items there too.
    auto inline_rig = dyntex::load_shot(write(good(), "inline.shot.json"), set({"/rig/groups/g/tau0=3", "/rig/bones/b/layer=stem"}));
    ASSERT_TRUE(inline_rig) << inline_rig.error().to_string();
    EXPECT_EQ(inline_rig->rig.groups[0].tau0_s, 3);
}
