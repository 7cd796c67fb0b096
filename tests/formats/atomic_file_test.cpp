// Temporaries beside their final names (formats/json atomic_file): unique across the machines
// that write into one shared folder, and only a dead writer's on this machine are cleaned up.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "dyntex/formats/atomic_file.hpp"

namespace fs = std::filesystem;
using namespace dyntex;

namespace {

// A process id that is surely gone: a child that has exited and been reaped.
pid_t dead_pid() {
    const pid_t pid = fork();
    if (pid == 0) _exit(0);
    int status = 0;
    waitpid(pid, &status, 0);
    return pid;
}

}  // namespace

TEST(AtomicFile, TemporaryNamesCarryTheMachineAndKeepTheExtension) {
    const std::string a = temporary_path_for("/plates/shot.1001.exr");
    const std::string b = temporary_path_for("/plates/shot.1001.exr");
    EXPECT_NE(a, b);
    const fs::path p(a);
    EXPECT_EQ(p.parent_path(), "/plates");
    EXPECT_EQ(p.extension(), ".exr");
    const std::string name = p.filename().string();
    ASSERT_EQ(name.rfind(".shot.1001.tmp-", 0), 0u) << name;
    // "<host>-<pid>-<n>": the host is this machine's name, made safe for the field.
    char host[256] = {};
    ASSERT_EQ(gethostname(host, sizeof host - 1), 0);
    std::string tag(host);
    for (char& c : tag)
        if (!std::isalnum(static_cast<unsigned char>(c)) && c != '.' && c != '_') c = '_';
    EXPECT_NE(name.find(".tmp-" + tag + "-" + std::to_string(getpid()) + "-"), std::string::npos) << name;
}

TEST(AtomicFile, OnlyThisMachinesDeadWritersTemporariesAreRemoved) {
    const fs::path dir = fs::temp_directory_path() / ("dyntex_atomic_file_stale_" + std::to_string(getpid()));
    fs::remove_all(dir);
    fs::create_directories(dir);
    const std::string final_path = (dir / "shot.1001.exr").string();
    // This machine's field, as temporary_path_for() writes it.
    const std::string mine = fs::path(temporary_path_for(final_path)).filename().string();
    const std::string prefix = ".shot.1001.tmp-";
    const std::string host = mine.substr(prefix.size(), mine.find('-' + std::to_string(getpid()) + '-') - prefix.size());
    const std::string dead = std::to_string(dead_pid()), alive = std::to_string(getppid());
    const std::vector<std::pair<std::string, bool>> files = {
        {prefix + host + "-" + dead + "-0.exr", true},             // this machine, writer gone
        {prefix + dead + "-3.exr", true},                          // the name before the host was in it
        {prefix + host + "-" + alive + "-0.exr", false},           // this machine, writer running
        {prefix + "render_node_7-" + dead + "-0.exr", false},      // another machine: its pid says nothing here
        {prefix + "render_node_7.farm-" + alive + "-1.exr", false},
        {prefix + host + "-" + dead + "-0.png", false},            // another file's
        {prefix + "junk.exr", false},
        {"shot.1001.exr", false},
    };
    for (const auto& [name, _] : files) std::ofstream(dir / name) << "x";
    EXPECT_EQ(remove_stale_temporaries(final_path), 2);
    for (const auto& [name, removed] : files) EXPECT_EQ(fs::exists(dir / name), !removed) << name;
    fs::remove_all(dir);
}

// A set of files (a .usda or .gltf and its textures) appears under its final names only on
// commit(), in the order given; dropped uncommitted, it leaves nothing. The folder of a writer
// that died is a stale temporary like a file.
TEST(AtomicFile, AFileSetAppearsWholeOrNotAtAll) {
    const fs::path dir = fs::temp_directory_path() / ("dyntex_atomic_file_set_" + std::to_string(getpid()));
    fs::remove_all(dir);
    const std::string target = (dir / "out" / "cards.usda").string();
    {
        Result<TemporaryFileSet> set = TemporaryFileSet::beside(target);
        ASSERT_TRUE(set) << set.error().to_string();
        ASSERT_TRUE(set->write("cards_leaf.png", "png"));
        EXPECT_FALSE(fs::exists(dir / "out" / "cards_leaf.png"));
    }
    ASSERT_TRUE(fs::is_directory(dir / "out"));
    EXPECT_TRUE(fs::is_empty(dir / "out"));
    {
        Result<TemporaryFileSet> set = TemporaryFileSet::beside(target);
        ASSERT_TRUE(set);
        ASSERT_TRUE(set->write("cards_leaf.png", "png"));
        ASSERT_TRUE(set->write("cards.usda", "#usda 1.0"));
        ASSERT_TRUE(set->commit({"cards_leaf.png", "cards.usda"}));
    }
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(dir / "out")) names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end());
    EXPECT_EQ(names, (std::vector<std::string>{"cards.usda", "cards_leaf.png"}));
    // A commit that fails part way (here the third file's target is a folder) puts back what the
    // renames before it replaced, or removes what they added: the old set stays whole.
    auto text = [](const fs::path& p) {
        std::ifstream f(p);
        return std::string(std::istreambuf_iterator<char>(f), {});
    };
    fs::create_directories(dir / "out" / "cards_bark.png" / "in_the_way");
    {
        Result<TemporaryFileSet> set = TemporaryFileSet::beside(target);
        ASSERT_TRUE(set);
        ASSERT_TRUE(set->write("cards_leaf.png", "png 2"));
        ASSERT_TRUE(set->write("cards_stem.png", "new"));
        ASSERT_TRUE(set->write("cards_bark.png", "new"));
        ASSERT_TRUE(set->write("cards.usda", "#usda 1.0 second"));
        const Status st = set->commit({"cards_leaf.png", "cards_stem.png", "cards_bark.png", "cards.usda"});
        ASSERT_FALSE(st);
        EXPECT_NE(st.error().to_string().find("cards_bark.png"), std::string::npos) << st.error().to_string();
        EXPECT_NE(st.error().to_string().find("are back as they were"), std::string::npos) << st.error().to_string();
    }
    EXPECT_EQ(text(dir / "out" / "cards_leaf.png"), "png");
    EXPECT_EQ(text(dir / "out" / "cards.usda"), "#usda 1.0");
    EXPECT_FALSE(fs::exists(dir / "out" / "cards_stem.png"));
    fs::remove_all(dir / "out" / "cards_bark.png");
    names.clear();
    for (const auto& e : fs::directory_iterator(dir / "out")) names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end());
    EXPECT_EQ(names, (std::vector<std::string>{"cards.usda", "cards_leaf.png"}));  // and no temporaries
    // A commit over the old set replaces it, and the old files go with the private folder.
    {
        Result<TemporaryFileSet> set = TemporaryFileSet::beside(target);
        ASSERT_TRUE(set);
        ASSERT_TRUE(set->write("cards_leaf.png", "png 3"));
        ASSERT_TRUE(set->write("cards.usda", "#usda 1.0 third"));
        ASSERT_TRUE(set->commit({"cards_leaf.png", "cards.usda"}));
    }
    EXPECT_EQ(text(dir / "out" / "cards_leaf.png"), "png 3");
    EXPECT_EQ(text(dir / "out" / "cards.usda"), "#usda 1.0 third");
    EXPECT_EQ(std::distance(fs::directory_iterator(dir / "out"), fs::directory_iterator{}), 2);
    // A dead writer's folder (this machine, its pid gone) is removed with its files.
    const std::string mine = fs::path(temporary_path_for(target)).filename().string();
    const std::string dead_name = mine.substr(0, mine.find('-' + std::to_string(getpid()) + '-')) + "-" +
                                  std::to_string(dead_pid()) + "-0.usda";
    fs::create_directories(dir / "out" / dead_name);
    std::ofstream(dir / "out" / dead_name / "cards_leaf.png") << "x";
    EXPECT_EQ(remove_stale_temporaries(target), 1);
    EXPECT_FALSE(fs::exists(dir / "out" / dead_name));
    fs::remove_all(dir);
}
