// Shot and rig loading: a good shot fills ShotData; a bad one names the file, the JSON pointer and
// the problem (issue 2, "Done when").
#include <gtest/gtest.h>

#include <map>
#include <unistd.h>

#include <filesystem>
#include <fstream>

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
