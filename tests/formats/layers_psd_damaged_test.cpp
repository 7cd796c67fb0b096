// The PSD parsers dyntex runs in its own process (psd_scan, psd_deep: OpenImageIO runs in a
// child with a deadline) on damaged files: psd-tools' files and dyntex-written ones, cut short
// at many lengths and with bytes overwritten (a fixed seed). Each read must end, with either a
// result or an error naming the file; never a crash or a hang. Run under
// AddressSanitizer too (the README's "File formats" says how).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <cstdlib>

#include "../../formats/layers/src/psd_deep.hpp"
#include "../../formats/layers/src/psd_path.hpp"
#include "../../formats/layers/src/psd_scan.hpp"
#include "dyntex/formats/layer_stack_io.hpp"
#include "dyntex/formats/psd_writer.hpp"
#include "bundled_colour.hpp"

using namespace dyntex;
using namespace dyntex::detail;
namespace fs = std::filesystem;

namespace {

std::string bytes_of(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), {}};
}

// Everything psd_scan and psd_deep would be asked of the file by read_psd.
void read_in_process(const std::string& path) {
    auto scan = scan_psd(path);
    if (!scan) {
        EXPECT_EQ(scan.error().file, path);
        return;
    }
    for (const bool deep : {false, true}) {
        const auto& records = deep ? scan->deep_records : scan->records;
        if (deep ? !scan->deep_records_ok : !scan->records_ok) continue;
        const int depth = deep ? scan->deep_depth : 8;
        auto layers = decode_psd_layers(path, *scan, records, depth);
        if (!layers) {
            EXPECT_EQ(layers.error().file, path);
        }
        for (const PsdLayerRecord& r : records) {
            if (r.has_vector_mask) {
                auto vm = parse_psd_vector_mask(r.vector_mask);
                // Whatever damage leaves of the path, its coverage is a picture in 0..1.
                if (vm) {
                    for (float v : psd_vector_mask_coverage(vm.value(), scan->width, scan->height, r.left, r.top,
                                                            std::min(r.right - r.left, 256), std::min(r.bottom - r.top, 256)))
                        ASSERT_TRUE(v >= 0.0f && v <= 1.0f) << path;
                }
            }
            if (!r.user_mask.present) continue;
            auto m = decode_psd_user_mask(path, *scan, r, depth);
            if (!m) {
                EXPECT_EQ(m.error().file, path);
            }
        }
    }
}

}  // namespace

// More with DYNTEX_FUZZ_OVERWRITES=N (the default 48 a file keeps the suite quick).
TEST(LayersPsdDamaged, EveryCutAndOverwriteEndsInAResultOrAnError) {
    const char* env = std::getenv("DYNTEX_FUZZ_OVERWRITES");
    const int kOverwrites = env ? std::max(1, std::atoi(env)) : 48;
    // DYNTEX_FUZZ_FULL=1: each damaged file through read_psd too (slow: a child process a read).
    const bool full = std::getenv("DYNTEX_FUZZ_FULL") != nullptr;
    std::vector<fs::path> sources;
    for (const auto& e : fs::directory_iterator(fs::path(DYNTEX_SHARED_DIR) / "testdata" / "psd-tools"))
        if (e.path().extension() == ".psd") sources.push_back(e.path());
    std::sort(sources.begin(), sources.end());
    // A dyntex-written file with a group, a mask with parameters and a clipped layer: records the
    // others lack.
    const fs::path dir = fs::path(DYNTEX_BINARY_DIR) / "layers_psd_damaged_test";
    fs::create_directories(dir);
    {
        PsdDocument doc;
        doc.width = doc.height = 16;
        PsdLayer a;
        a.name = "a";
        a.width = a.height = 12;
        a.rgba.assign(12 * 12 * 4, 200);
        PsdMask m;
        m.x = 2, m.y = 2, m.width = 8, m.height = 8;
        m.values.assign(64, 128);
        m.density = 100;
        m.feather_px = 1.5;
        a.mask = m;
        PsdLayer b = a;
        b.name = "b";
        b.clipped = true;
        b.mask.reset();
        doc.layers = {psd_group_end(), a, b, psd_group("g", 0.5, "mul ")};
        ASSERT_TRUE(write_psd((dir / "written.psd").string(), doc));
        sources.push_back(dir / "written.psd");
    }
    std::mt19937 rng(20261215);
    const fs::path bad = dir / "damaged.psd";
    int reads = 0;
    for (const fs::path& src : sources) {
        const std::string good = bytes_of(src);
        ASSERT_GT(good.size(), 64u) << src;
        std::vector<std::string> variants;
        for (int k = 1; k <= 24; ++k) variants.push_back(good.substr(0, good.size() * k / 25));
        for (int k = 0; k < kOverwrites; ++k) {
            std::string v = good;
            // Mostly the header and the layer records, where the lengths and rectangles are.
            const std::size_t span = std::min<std::size_t>(v.size(), k % 2 ? 4096 : v.size());
            for (int n = 0; n < 1 + k % 4; ++n) {
                const std::size_t at = std::uniform_int_distribution<std::size_t>(0, span - 1)(rng);
                v[at] = static_cast<char>(k % 3 == 0 ? 0xff : std::uniform_int_distribution<int>(0, 255)(rng));
            }
            variants.push_back(std::move(v));
        }
        for (const std::string& v : variants) {
            std::ofstream(bad, std::ios::binary | std::ios::trunc) << v;
            SCOPED_TRACE(src.filename().string());
            read_in_process(bad.string());
            if (full) {
                // The whole reader: OpenImageIO in its child, then masks, groups, clipping and
                // the flattened-picture check on what it gives.
                LayerReadOptions o;
                o.timeout_s = 5;
                o.check_flattened = true;
                auto r = read_psd(bad.string(), test::bundled_colour_config(), o);
                if (!r) {
                    EXPECT_EQ(r.error().file, bad.string());
                }
            }
            ++reads;
        }
    }
    EXPECT_EQ(reads, static_cast<int>(sources.size()) * (24 + kOverwrites));
    EXPECT_GT(sources.size(), 20u);
}
