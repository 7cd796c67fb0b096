// USD writer: the pointcache's points (in the card's plane, placed at its depth by a translate)
// equal dyntex's own deformation within the fixed-point rounding, still meshes are not time-sampled, the loop's closing sample is the first; the text
// streams in pieces that add up to usda_text; the USDZ package is a stored zip whose file data
// all start at multiples of 64 bytes, with CRCs checked by an independent bitwise CRC-32.
// (Pixar's own checks of the same files: tests/interop/test_export.py.)
#include <gtest/gtest.h>

#include <cerrno>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "dyntex/formats/usd_writer.hpp"
#include "dyntex/formats/usdz_package.hpp"
#include "gltf_synthetic_scene.hpp"

namespace fs = std::filesystem;
using namespace dyntex;

namespace {

fs::path temp_dir(const std::string& name) {
    const fs::path d = fs::temp_directory_path() / ("dyntex_usd_test_" + name + "_" + std::to_string(getpid()));
    fs::create_directories(d);
    return d;
}

std::string read_all(const fs::path& p) {
    std::ifstream f(p, std::ios::binary);
    std::ostringstream s;
    s << f.rdbuf();
    return s.str();
}

/// CRC-32 (IEEE 802.3, reflected 0xEDB88320), bit by bit: the reference for zlib's table version.
std::uint32_t crc32_bitwise(std::string_view b) {
    std::uint32_t c = 0xffffffffu;
    for (unsigned char x : b) {
        c ^= x;
        for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1u)));
    }
    return ~c;
}

std::uint32_t u16(const std::string& z, std::size_t at) {
    return static_cast<unsigned char>(z[at]) | static_cast<unsigned char>(z[at + 1]) << 8;
}
std::uint32_t u32(const std::string& z, std::size_t at) { return u16(z, at) | u16(z, at + 2) << 16; }

struct ZipFileEntry {
    std::string name;
    std::uint64_t data_offset;
    std::string data;
};

/// Reads a stored zip from its end-of-central-directory record, checking every local header
/// against its central entry; fails the test on any inconsistency.
std::vector<ZipFileEntry> read_stored_zip(const std::string& z) {
    std::vector<ZipFileEntry> out;
    EXPECT_GE(z.size(), 22u);
    if (z.size() < 22) return out;
    const std::size_t eocd = z.size() - 22;
    EXPECT_EQ(u32(z, eocd), 0x06054b50u);
    const std::uint32_t n = u16(z, eocd + 10);
    std::size_t cd = u32(z, eocd + 16);
    EXPECT_EQ(cd + u32(z, eocd + 12), eocd);
    for (std::uint32_t i = 0; i < n; ++i) {
        EXPECT_EQ(u32(z, cd), 0x02014b50u);
        const std::uint32_t method = u16(z, cd + 10), crc = u32(z, cd + 16), csize = u32(z, cd + 20), usize = u32(z, cd + 24);
        const std::uint32_t nlen = u16(z, cd + 28), xlen = u16(z, cd + 30), clen = u16(z, cd + 32);
        const std::size_t local = u32(z, cd + 42);
        const std::string name = z.substr(cd + 46, nlen);
        EXPECT_EQ(method, 0u) << name;
        EXPECT_EQ(csize, usize) << name;
        EXPECT_EQ(u32(z, local), 0x04034b50u) << name;
        EXPECT_EQ(u16(z, local + 8), 0u) << name;
        EXPECT_EQ(u32(z, local + 14), crc) << name;
        EXPECT_EQ(u32(z, local + 18), csize) << name;
        EXPECT_EQ(z.substr(local + 30, u16(z, local + 26)), name);
        const std::size_t data = local + 30 + u16(z, local + 26) + u16(z, local + 28);
        ZipFileEntry e{name, data, z.substr(data, usize)};
        EXPECT_EQ(crc32_bitwise(e.data), crc) << name;
        out.push_back(std::move(e));
        cd += 46 + nlen + xlen + clen;
    }
    return out;
}

/// The text of `def Mesh "name"` up to the next prim of the root.
std::string mesh_block(const std::string& text, const std::string& name) {
    const std::size_t a = text.find("def Mesh \"" + name + "\"");
    if (a == std::string::npos) return {};
    const std::size_t b = text.find("\n    def ", a + 1);
    return text.substr(a, b == std::string::npos ? std::string::npos : b - a);
}

std::vector<glm::dvec3> parse_points(const std::string& list) {
    static const std::regex tuple(R"(\(([-0-9.e]+),([-0-9.e]+),([-0-9.e]+)\))");
    std::vector<glm::dvec3> out;
    for (std::sregex_iterator it(list.begin(), list.end(), tuple), end; it != end; ++it)
        out.push_back({std::stod((*it)[1]), std::stod((*it)[2]), std::stod((*it)[3])});
    return out;
}

/// Every key of the pointcache against deformed_points. `open_ended`: how many meshes' closing
/// sample differs from their first.
void check_pointcache(const ExportScene& s, int& open_ended) {
    open_ended = 0;
    const std::string text = usda_text(s, UsdMode::PointCache, "x");
    const std::vector<std::string> names = mesh_names(s);
    const int nf = loop_frames(s);
    ASSERT_GT(nf, 2);
    int animated = 0, still = 0;
    for (std::size_t m = 0; m < s.meshes.size(); ++m) {
        const std::string block = mesh_block(text, names[m]);
        ASSERT_FALSE(block.empty()) << names[m];
        bool moves = false;
        for (const CardVertex& v : s.meshes[m].vertices) moves = moves || v.weights[0] > 0;
        const std::size_t ts = block.find("points.timeSamples = {");
        if (!moves) {
            ++still;
            EXPECT_EQ(ts, std::string::npos) << names[m] << ": a still mesh gets its points once";
            continue;
        }
        ++animated;
        ASSERT_NE(ts, std::string::npos) << names[m];
        // The plane's depth is the mesh's translate.
        const double layer_z = to_export_space(s, {0, 0}, s.meshes[m].layer).z;
        ASSERT_GT(layer_z, 0);
        const std::size_t tr = block.find("double3 xformOp:translate = (0, 0, ");
        ASSERT_NE(tr, std::string::npos);
        EXPECT_EQ(std::stod(block.substr(tr + 35)), layer_z);
        EXPECT_NE(block.find("uniform token[] xformOpOrder = [\"xformOp:translate\"]"), std::string::npos);
        // One line per key: "<indent><frame>: [(x,y,z),...]," (deeper in a layer group's scope)
        std::vector<std::string> lines;
        std::istringstream in(block.substr(ts));
        std::string line;
        std::getline(in, line);
        while (std::getline(in, line) && line.find('}') == std::string::npos) lines.push_back(line);
        ASSERT_EQ(lines.size(), static_cast<std::size_t>(nf + 1)) << "every frame of one loop and the closing one";
        for (int k = 0; k <= nf; ++k) {
            const std::string key = std::to_string(s.start_frame + k) + ": [";
            ASSERT_EQ(lines[k].find(key), lines[k].find_first_not_of(' ')) << lines[k].substr(0, 40);
            const std::vector<glm::dvec3> p = parse_points(lines[k]);
            const std::vector<glm::dvec3> ref = deformed_points(s, s.meshes[m], key_time(s, k));
            ASSERT_EQ(p.size(), ref.size());
            double err = 0;
            for (std::size_t v = 0; v < p.size(); ++v) {
                EXPECT_EQ(p[v].z, 0.0) << "points in the card's plane";
                err = std::max(err, glm::length(p[v] + glm::dvec3(0, 0, layer_z) - ref[v]));
            }
            // Fixed point: each coordinate within half of 10^-kPointCacheDecimals.
            EXPECT_LE(err, std::sqrt(3.0) * 0.5e-5 + 1e-12) << names[m] << " key " << k;
        }
        if (lines.front().substr(lines.front().find(':')) != lines.back().substr(lines.back().find(':'))) ++open_ended;
    }
    EXPECT_GE(animated, 1);
    EXPECT_GE(still, 1);
    EXPECT_EQ(text.find("-0,"), std::string::npos) << "no negative zero";
    EXPECT_EQ(text.find("-0)"), std::string::npos) << "no negative zero";
}

}  // namespace

TEST(UsdPointCache, SamplesEqualDyntexDeformationAndLoopCloses) {
    int open_ended = -1;
    check_pointcache(export_fixture::small_scene(), open_ended);
    EXPECT_EQ(open_ended, 0) << "a loop's closing sample is its first";
}

TEST(UsdPointCache, MotionThatDoesNotLoopGetsItsOwnLastSample) {
    ExportScene s = export_fixture::small_scene();
    s.motion.periodic = false;
    // The free tree walks away: its root x sampled along a ramp of 100 px over the clip.
    bool found = false;
    for (Channel& c : s.motion.channels)
        if (c.kind == ChannelKind::RootX) {
            c = Channel{};
            c.kind = ChannelKind::RootX;
            c.index = 5;
            c.t0 = 0;
            c.dt = s.period / 10;
            for (int i = 0; i <= 10; ++i) c.samples.push_back(10.0 * i);
            found = true;
        }
    ASSERT_TRUE(found);
    int open_ended = -1;
    check_pointcache(s, open_ended);
    EXPECT_EQ(open_ended, 1) << "the walking tree ends where it ends; the fixed one loops anyway";
}

TEST(UsdPointCache, OutOfRangePointsAreRefusedAndNothingIsWritten) {
    ExportScene s = export_fixture::small_scene();
    s.pixels_per_metre = 1e-3;  // the canvas spans hundreds of km
    const fs::path dir = temp_dir("range");
    const Status st = write_usda(s, (dir / "far.usda").string(), UsdMode::PointCache);
    ASSERT_FALSE(st.is_ok());
    EXPECT_NE(st.error().where.find("mesh '"), std::string::npos) << st.error().to_string();
    EXPECT_FALSE(fs::exists(dir / "far.usda"));
    for (const auto& e : fs::directory_iterator(dir)) EXPECT_EQ(e.path().extension(), ".png") << e.path();
    fs::remove_all(dir);
}

TEST(UsdText, StreamsInPiecesThatMakeTheWholeAndStopsAtASinkError) {
    // 1,000 joints x 240 frames: tens of MB of text, more than one piece.
    const ExportScene s = export_fixture::bamboo_scene(20, 10, 4, 10.0, 24.0);
    for (UsdMode mode : {UsdMode::Skel, UsdMode::PointCache}) {
        std::string joined;
        int pieces = 0;
        ASSERT_TRUE(stream_usda(s, mode, "x", [&](std::string_view p) -> Status {
                        joined += p;
                        ++pieces;
                        return {};
                    }).is_ok());
        EXPECT_GT(pieces, 1);
        EXPECT_EQ(joined, usda_text(s, mode, "x"));
        int calls = 0;
        const Status st = stream_usda(s, mode, "x", [&](std::string_view) -> Status {
            return ++calls == 2 ? Status(Error{"sink", "", "disk full"}) : Status{};
        });
        ASSERT_FALSE(st.is_ok());
        EXPECT_EQ(st.error().message, "disk full");
    }
}

TEST(Usdz, StoredZipWithEveryFileAlignedTo64Bytes) {
    const fs::path dir = temp_dir("zip");
    const std::string path = (dir / "a.usdz").string();
    std::vector<std::pair<std::string, std::string>> files;
    // Names of every length mod 64, so each padding case (none, < 4 bytes, more) happens.
    for (int i = 0; i < 70; ++i) files.emplace_back(std::string(static_cast<std::size_t>(i + 1), 'n') + ".png", std::string(static_cast<std::size_t>(i * 37 % 101), static_cast<char>('a' + i % 26)));
    files.insert(files.begin(), {"root.usda", "#usda 1.0\n"});
    {
        UsdzWriter w;
        ASSERT_TRUE(w.open(path).is_ok());
        for (const auto& [name, data] : files) {
            ASSERT_TRUE(w.begin_file(name).is_ok());
            // In two pieces: the CRC runs across appends.
            ASSERT_TRUE(w.append(std::string_view(data).substr(0, data.size() / 2)).is_ok());
            ASSERT_TRUE(w.append(std::string_view(data).substr(data.size() / 2)).is_ok());
            ASSERT_TRUE(w.end_file().is_ok());
        }
        ASSERT_TRUE(w.finish().is_ok());
        for (const auto& e : w.entries()) EXPECT_EQ(e.data_offset % kUsdzAlignment, 0u) << e.name;
    }
    const std::vector<ZipFileEntry> got = read_stored_zip(read_all(path));
    ASSERT_EQ(got.size(), files.size());
    for (std::size_t i = 0; i < got.size(); ++i) {
        EXPECT_EQ(got[i].name, files[i].first);
        EXPECT_EQ(got[i].data, files[i].second) << got[i].name;
        EXPECT_EQ(got[i].data_offset % 64, 0u) << got[i].name;
    }
    // A temporary that cannot be made: the error names the package it was to become (the file
    // the user asked for) and says which temporary failed, and why.
    UsdzWriter bad;
    const std::string tmp = (dir / "no_such_folder" / ".a.tmp.usdz").string();
    const Status st = bad.open(tmp, path);
    ASSERT_FALSE(st.is_ok());
    EXPECT_EQ(st.error().file, path);
    EXPECT_EQ(st.error().message, "cannot create " + tmp + ": " + std::strerror(ENOENT));
    fs::remove_all(dir);
}

TEST(Usdz, PackageHoldsTheLayerFirstAndItsTexturesAtTheirRelativePaths) {
    const ExportScene s = export_fixture::small_scene();
    const fs::path dir = temp_dir("pkg");
    ASSERT_TRUE(write_usda(s, (dir / "shot.usdz").string(), UsdMode::Skel).is_ok());
    // Only the package: no PNGs or temporaries beside it.
    std::vector<std::string> beside;
    for (const auto& e : fs::directory_iterator(dir)) beside.push_back(e.path().filename().string());
    EXPECT_EQ(beside, std::vector<std::string>{"shot.usdz"});
    const std::vector<ZipFileEntry> got = read_stored_zip(read_all(dir / "shot.usdz"));
    ASSERT_EQ(got.size(), 1 + s.meshes.size());
    EXPECT_EQ(got[0].name, "shot.usda");
    EXPECT_EQ(got[0].data, usda_text(s, UsdMode::Skel, "shot"));
    for (std::size_t i = 1; i < got.size(); ++i) {
        EXPECT_NE(got[0].data.find("@./" + got[i].name + "@"), std::string::npos) << got[i].name;
        EXPECT_EQ(got[i].data.substr(1, 3), "PNG") << got[i].name;
    }
    EXPECT_EQ(write_usda(s, (dir / "x.usdc").string(), UsdMode::Skel).error().exit_code, 2);
    fs::remove_all(dir);
}
