// Rig benchmark (issue 5, "Speed"): automatic skeleton + regions for the bamboo example in under
// 0.5 s, the regions alone under 10 ms, on one core. Two inputs: the bundled example
// (pipeline_examples/bamboo, its own 957-bone rig and an automatic one) and a synthetic bamboo
// drawn here on full-canvas layers (the worst case: no layer is cropped to its content).
// Times are best-of-n wall clock and, under "cpu", process CPU time (the machine is shared, so
// wall time includes waiting for the core). Prints JSON; "map_hash" fingerprints the regions so a faster version can show identical results.
// "masks_s" / "regions_from_masks_s": the stack's opaque masks built once (rig-independent), then
// the regions from them ("from_masks_identical": same maps as from the stack). The 10 ms target
// is read against "regions_from_masks_s": the correspondence itself, given which pixels are
// opaque; "regions_s" adds the pass over the float layers (16 bytes a pixel) that finds them.
// "regions_no_report_s": the regions alone, no per-layer report asked (a caller that needs only
// the maps): a boneless layer (the bamboo's 2 Mpx background) is then not read at all.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <utility>
#include <ctime>
#include <string>
#include <vector>

#include <glm/geometric.hpp>

#include "dyntex/formats/colour.hpp"
#include "dyntex/formats/layer_stack_io.hpp"
#include "dyntex/formats/shot_json.hpp"
#include "dyntex/rig/auto_skeleton.hpp"
#include "dyntex/rig/opaque_masks.hpp"
#include "dyntex/rig/regions.hpp"

using namespace dyntex;

namespace {

struct Stroke { glm::dvec2 a, b; double r; };

void draw(Layer& L, const Stroke& s) {
    const int x0 = std::max(0, int(std::min(s.a.x, s.b.x) - s.r - 1)), x1 = std::min(L.image.width - 1, int(std::max(s.a.x, s.b.x) + s.r + 1));
    const int y0 = std::max(0, int(std::min(s.a.y, s.b.y) - s.r - 1)), y1 = std::min(L.image.height - 1, int(std::max(s.a.y, s.b.y) + s.r + 1));
    const glm::dvec2 ab = s.b - s.a;
    for (int y = y0; y <= y1; ++y)
        for (int x = x0; x <= x1; ++x) {
            const glm::dvec2 p(x + 0.5, y + 0.5);
            const double t = std::clamp(glm::dot(p - s.a, ab) / glm::dot(ab, ab), 0.0, 1.0);
            if (glm::length(p - (s.a + t * ab)) < s.r) {
                float* px = L.image.at(x, y);
                px[0] = 0.2f; px[1] = 0.5f; px[2] = 0.1f; px[3] = 1.0f;
            }
        }
}

Layer blank(const char* name, int w, int h) {
    Layer L;
    L.name = name;
    L.image.width = w;
    L.image.height = h;
    L.image.pixels.assign(static_cast<std::size_t>(w) * h * 4, 0.0f);
    return L;
}

LayerStack bamboo() {
    const int W = 1920, H = 1080;
    LayerStack st;
    st.canvas_width = W;
    st.canvas_height = H;
    Layer bg = blank("background", W, H), culm = blank("culm", W, H), branch = blank("branch", W, H), leaf = blank("leaf", W, H);
    for (auto& p : bg.image.pixels) p = 1.0f;
    for (int c = 0; c < 8; ++c) {
        const double x = 180 + 220 * c, lean = (c % 3 - 1) * 40.0;
        const glm::dvec2 base(x, 1040), top(x + lean, 90);
        draw(culm, {base, top, 7});
        for (int k = 0; k < 10; ++k) {
            const double f = 0.25 + 0.07 * k;
            const glm::dvec2 j = base + f * (top - base);
            const double side = (k % 2) ? 1 : -1;
            const glm::dvec2 tip = j + glm::dvec2(side * 90, -45);
            draw(branch, {j, tip, 2.5});
            for (int l = 0; l < 3; ++l) {
                const glm::dvec2 s = j + (0.45 + 0.25 * l) * (tip - j) + glm::dvec2(0, 6);
                draw(leaf, {s, s + glm::dvec2(side * 20, 38 - 12 * l), 4});
            }
        }
    }
    st.layers = {bg, culm, branch, leaf};
    return st;
}

/// Process CPU time (s): what one core spent, whoever else shares it (the machine is shared).
double cpu_now() {
    timespec ts{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

struct Timing { double wall = 1e30, cpu = 1e30; };

/// Best of n runs, wall clock and CPU time.
template <class F>
Timing best_of(int n, F&& f) {
    Timing best;
    for (int i = 0; i < n; ++i) {
        const auto t0 = std::chrono::steady_clock::now();
        const double c0 = cpu_now();
        f();
        best.cpu = std::min(best.cpu, cpu_now() - c0);
        best.wall = std::min(best.wall, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    }
    return best;
}

/// FNV-1a over every region map (labels, in-region flags, polygons): equal results, equal hash.
std::uint64_t map_hash(const std::vector<RegionMap>& maps) {
    std::uint64_t h = 1469598103934665603ull;
    auto mix = [&](const void* p, std::size_t n) {
        const auto* c = static_cast<const unsigned char*>(p);
        for (std::size_t i = 0; i < n; ++i) { h ^= c[i]; h *= 1099511628211ull; }
    };
    for (const auto& m : maps) {
        if (m.bone.empty()) {  // a boneless layer's map: all -1, nothing in a region
            const int none = -1;
            const unsigned char zero = 0;
            const std::size_t n = static_cast<std::size_t>(m.width) * m.height;
            for (std::size_t i = 0; i < n; ++i) mix(&none, sizeof none);
            for (std::size_t i = 0; i < n; ++i) mix(&zero, 1);
        } else {
            mix(m.bone.data(), m.bone.size() * sizeof(int));
            mix(m.in_region.data(), m.in_region.size());
        }
        for (const auto& r : m.regions) { mix(&r.bone, sizeof r.bone); mix(r.a.data(), sizeof r.a); }
    }
    return h;
}

/// Regions (and card meshes) of `rig` on `st`; with `automatic`, the rig is built first.
std::string run_case(const char* label, const LayerStack& st, RigData rig, bool automatic, double ground_y) {
    AutoSkeletonOptions ao;
    ao.ground_y_px = ground_y;
    RegionOptions ro;
    Timing t_skel{0, 0};
    if (automatic) t_skel = best_of(5, [&] { rig = auto_skeleton(st, ao).value(); });
    std::vector<RegionMap> maps;
    std::vector<LayerRegionReport> rep;
    const Timing t_reg = best_of(7, [&] { maps = compute_regions(rig, st, ro, &rep).value(); });
    std::vector<RegionMap> maps_q;
    const Timing t_reg_q = best_of(7, [&] { maps_q = compute_regions(rig, st, ro).value(); });
    // The stack's opaque masks once (rig-independent: one read of the float alpha), then the
    // regions from them; same maps, bit for bit (checked below).
    OpaqueMasks masks;
    const Timing t_masks = best_of(7, [&] { masks = opaque_masks(st, ro.alpha_threshold); });
    std::vector<RegionMap> maps_m;
    const Timing t_reg_m = best_of(7, [&] { maps_m = compute_regions(rig, st, masks, ro, &rep).value(); });
    const bool same = map_hash(maps_m) == map_hash(maps) && map_hash(maps_q) == map_hash(maps);
    CardSet cards;
    const Timing t_cards = best_of(3, [&] { cards = build_cards(rig, st, ro, maps).value(); });
    long opaque = 0, covered = 0, verts = 0, tris = 0, px = 0;
    for (const auto& r : rep) { opaque += r.opaque_pixels; covered += r.covered_pixels; }
    for (const auto& L : st.layers) px += static_cast<long>(L.image.width) * L.image.height;
    for (const auto& m : cards.meshes) { verts += static_cast<long>(m.vertices.size()); tris += static_cast<long>(m.triangles.size()); }
    char buf[2400];
    std::snprintf(buf, sizeof buf,
                  "    {\"input\": \"%s\", \"layers\": %zu, \"layer_pixels\": %ld, \"opaque_pixels\": %ld,\n"
                  "     \"bones\": %zu, \"nodes\": %zu, \"auto_skeleton_s\": %.5f, \"regions_s\": %.5f,\n"
                  "     \"skeleton_plus_regions_s\": %.5f, \"card_meshes_s\": %.5f,\n"
                  "     \"cpu\": {\"auto_skeleton_s\": %.5f, \"regions_s\": %.5f, \"skeleton_plus_regions_s\": %.5f, \"card_meshes_s\": %.5f},\n"
                  "     \"masks_s\": %.5f, \"regions_from_masks_s\": %.5f, \"regions_no_report_s\": %.5f,\n"
                  "     \"cpu_masks\": {\"masks_s\": %.5f, \"regions_from_masks_s\": %.5f, \"regions_no_report_s\": %.5f},\n"
                  "     \"from_masks_identical\": %s,\n"
                  "     \"card_vertices\": %ld, \"card_triangles\": %ld, \"coverage\": %.6f, \"map_hash\": \"%016llx\"}",
                  label, st.layers.size(), px, opaque, rig.bones.size(), rig.nodes.size(), t_skel.wall, t_reg.wall,
                  t_skel.wall + t_reg.wall, t_cards.wall, t_skel.cpu, t_reg.cpu, t_skel.cpu + t_reg.cpu, t_cards.cpu,
                  t_masks.wall, t_reg_m.wall, t_reg_q.wall, t_masks.cpu, t_reg_m.cpu, t_reg_q.cpu, same ? "true" : "false",
                  verts, tris, opaque ? double(covered) / double(opaque) : 1.0,
                  static_cast<unsigned long long>(map_hash(maps)));
    return buf;
}

}  // namespace

/// `bench_rig --regions N`: only the bundled bamboo's regions with its own rig, N runs each,
/// medians and minima (quick before/after comparisons on a noisy machine).
void regions_only(const LayerStack& st, const RigData& rig, int n) {
    RegionOptions ro;
    std::vector<RegionMap> maps;
    std::vector<LayerRegionReport> rep;
    auto stats = [&](auto&& f) {
        std::vector<double> t;
        for (int i = 0; i < n; ++i) {
            const auto t0 = std::chrono::steady_clock::now();
            f();
            t.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
        }
        std::sort(t.begin(), t.end());
        return std::pair<double, double>(t[t.size() / 2], t.front());
    };
    const auto r = stats([&] { maps = compute_regions(rig, st, ro, &rep).value(); });
    const auto q = stats([&] { maps = compute_regions(rig, st, ro).value(); });
    OpaqueMasks masks;
    const auto mk = stats([&] { masks = opaque_masks(st, ro.alpha_threshold); });
    std::vector<RegionMap> maps_m;
    const auto fm = stats([&] { maps_m = compute_regions(rig, st, masks, ro).value(); });
    std::printf("{\"runs\": %d, \"median\": {\"regions_s\": %.5f, \"regions_no_report_s\": %.5f, \"masks_s\": %.5f, \"regions_from_masks_s\": %.5f},\n"
                " \"min\": {\"regions_s\": %.5f, \"regions_no_report_s\": %.5f, \"masks_s\": %.5f, \"regions_from_masks_s\": %.5f},\n"
                " \"map_hash\": \"%016llx\", \"from_masks_identical\": %s}\n",
                n, r.first, q.first, mk.first, fm.first, r.second, q.second, mk.second, fm.second,
                static_cast<unsigned long long>(map_hash(maps)), map_hash(maps) == map_hash(maps_m) ? "true" : "false");
}

int main(int argc, char** argv) {
    std::vector<std::string> cases;
    const std::string shot_path = std::string(DYNTEX_SOURCE_DIR) + "/pipeline_examples/bamboo/bamboo.shot.json";
    auto shot = load_shot(shot_path);
    auto cc = ColourConfig::load("");
    if (!shot || !cc) {
        std::fprintf(stderr, "bench_rig: %s\n", (!shot ? shot.error() : cc.error()).to_string().c_str());
        return 1;
    }
    auto real = load_layer_stack(*shot, *cc);
    if (!real) {
        std::fprintf(stderr, "bench_rig: %s\n", real.error().to_string().c_str());
        return 1;
    }
    if (argc == 4 && std::string(argv[1]) == "--from-masks") {  // profiling: only the regions from masks
        const OpaqueMasks masks = opaque_masks(*real, 1.0 / 255);
        std::vector<LayerRegionReport> rep;
        for (int i = 0; i < std::atoi(argv[2]); ++i) (void)compute_regions(shot->rig, *real, masks, RegionOptions{}, &rep).value();
        return 0;
    }
    if (argc == 3 && std::string(argv[1]) == "--regions") {
        regions_only(*real, shot->rig, std::max(1, std::atoi(argv[2])));
        return 0;
    }
    cases.push_back(run_case("pipeline_examples/bamboo, shot rig", *real, shot->rig, false, shot->ground_y_px));
    cases.push_back(run_case("pipeline_examples/bamboo, automatic rig", *real, {}, true, shot->ground_y_px));
    cases.push_back(run_case("synthetic bamboo 1920x1080, 4 full-canvas layers, automatic rig", bamboo(), {}, true, -1));
    std::printf("{\n  \"bench\": \"rig\",\n  \"cases\": [\n");
    for (std::size_t i = 0; i < cases.size(); ++i) std::printf("%s%s\n", cases[i].c_str(), i + 1 < cases.size() ? "," : "");
    std::printf("  ],\n  \"targets\": {\"skeleton_plus_regions_s\": 0.5, \"regions_from_masks_s\": 0.010}\n}\n");
    return 0;
}
