// Export speed on the REAL bamboo (pipeline_examples/bamboo: ~1,000 joints, 240-frame loop, the
// card meshes build_cards gives today) and on a synthetic bamboo-sized rig (4k vertices): seconds
// and bytes of glb, gltf, usda (UsdSkel), usda (pointcache) and the two .usdz packages. The shot
// is loaded and baked as `dyntex run` does (load_shot, load_layer_stack, build_cards, bake_plant);
// only the writers are timed. Target: < 1 s each on one core: run under `taskset -c 0`.
//   bench_export [SHOT]     (default: the bundled bamboo)       Prints JSON.
#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <string>
#include <unistd.h>

#include "../tests/formats/gltf_synthetic_scene.hpp"
#include "dyntex/formats/colour.hpp"
#include "dyntex/formats/gltf_writer.hpp"
#include "dyntex/formats/layer_stack_io.hpp"
#include "dyntex/formats/shot_json.hpp"
#include "dyntex/formats/usd_writer.hpp"
#include "dyntex/plant/plant.hpp"
#include "dyntex/rig/regions.hpp"

using namespace dyntex;
namespace fs = std::filesystem;

namespace {

constexpr int kRepeats = 3;

struct Case { const char* name; const char* file; int usd; };  // usd: -1 glTF, 0 skel, 1 pointcache
const Case kCases[] = {{"glb", "x.glb", -1},           {"gltf", "x.gltf", -1},
                       {"usda_skel", "x.usda", 0},     {"usda_pointcache", "x_pc.usda", 1},
                       {"usdz_skel", "x.usdz", 0},     {"usdz_pointcache", "x_pc.usdz", 1}};

/// s of CPU this thread used (user + system): steadier than wall time on a shared machine.
double cpu_seconds() {
    timespec t{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
    return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

std::size_t animated_vertices(const ExportScene& s) {
    std::size_t n = 0;
    for (const CardMesh& m : s.meshes)
        for (const CardVertex& v : m.vertices)
            if (v.weights[0] > 0 || v.weights[1] > 0 || v.weights[2] > 0 || v.weights[3] > 0) ++n;
    return n;
}

/// Times every writer on `s`; prints one JSON object (no trailing newline). Returns failures.
int run_cases(const char* label, const ExportScene& s, const fs::path& dir) {
    std::size_t verts = 0;
    for (const auto& m : s.meshes) verts += m.vertices.size();
    const std::size_t moving = animated_vertices(s);
    const int nf = loop_frames(s);
    std::printf("  \"%s\": {\n    \"scene\": {\"joints\": %zu, \"frames\": %d, \"meshes\": %zu, \"vertices\": %zu, \"animated_vertices\": %zu},\n",
                label, s.rig.bones.size(), nf, s.meshes.size(), verts, moving);
    int failed = 0;
    double sec[6] = {}, cpu[6] = {};
    // Best of kRepeats: the machine is shared, and interference only ever adds time.
    for (int r = 0; r < kRepeats; ++r)
        for (std::size_t i = 0; i < 6; ++i) {
            const Case& c = kCases[i];
            const std::string path = (dir / c.file).string();
            if (r) fs::remove(path);
            const auto t0 = std::chrono::steady_clock::now();
            const double c0 = cpu_seconds();
            const Status st = c.usd < 0 ? write_gltf(s, path) : write_usda(s, path, c.usd ? UsdMode::PointCache : UsdMode::Skel);
            const double dc = cpu_seconds() - c0;
            const double dw = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            cpu[i] = r ? std::min(cpu[i], dc) : dc;
            sec[i] = r ? std::min(sec[i], dw) : dw;
            if (!st) { std::fprintf(stderr, "%s\n", st.error().to_string().c_str()); ++failed; }
        }
    // The pointcache text alone, into a sink that drops it: deformation + formatting, no file I/O.
    double format_cpu = 0;
    for (int r = 0; r < kRepeats; ++r) {
        const double f0 = cpu_seconds();
        (void)stream_usda(s, UsdMode::PointCache, "x", [](std::string_view) -> Status { return {}; });
        format_cpu = r ? std::min(format_cpu, cpu_seconds() - f0) : cpu_seconds() - f0;
    }
    std::printf("    \"seconds\": {");
    for (std::size_t i = 0; i < 6; ++i) std::printf("%s\"%s\": %.3f", i ? ", " : "", kCases[i].name, sec[i]);
    std::printf("},\n    \"cpu_seconds\": {");
    for (std::size_t i = 0; i < 6; ++i) std::printf("%s\"%s\": %.3f", i ? ", " : "", kCases[i].name, cpu[i]);
    std::printf(", \"pointcache_text_only\": %.3f", format_cpu);
    std::printf("},\n    \"bytes\": {");
    for (std::size_t i = 0; i < 6; ++i) {
        std::error_code ec;
        const auto n = fs::file_size(dir / kCases[i].file, ec);
        std::printf("%s\"%s\": %ju", i ? ", " : "", kCases[i].name, static_cast<std::uintmax_t>(ec ? 0 : n));
    }
    // Pointcache cost per animated vertex per time sample (frames of the loop + the closing one +
    // the rest default): what re-measures the figure when the card vertex count changes.
    const double samples = static_cast<double>(moving) * (nf + 2);
    std::printf("},\n    \"pointcache_cpu_ns_per_vertex_sample\": %.2f,\n    \"pointcache_text_only_ns_per_vertex_sample\": %.2f,\n"
                "    \"pointcache_bytes_per_vertex_sample\": %.2f\n  }",
                samples > 0 ? cpu[3] * 1e9 / samples : 0.0, samples > 0 ? format_cpu * 1e9 / samples : 0.0,
                samples > 0 ? static_cast<double>(fs::file_size(dir / kCases[3].file)) / samples : 0.0);
    for (const Case& c : kCases) fs::remove(dir / c.file);
    return failed;
}

/// The shot as `dyntex run` builds it: shot, colour config, layers, cards, a plant bake.
Result<ExportScene> real_scene(const std::string& shot_path) {
    Result<ShotData> shot = load_shot(shot_path);
    if (!shot) return shot.error();
    Result<ColourConfig> cc = ColourConfig::load(shot->ocio_config);
    if (!cc) return cc.error();
    Result<LayerStack> stack = load_layer_stack(*shot, *cc);
    if (!stack) return stack.error();
    Result<CardSet> cards = build_cards(shot->rig, *stack, RegionOptions{});
    if (!cards) return cards.error();
    if (shot->dynamics != Dynamics::Plant) return Error{shot_path, "dynamics", "bench_export bakes plant shots only"};
    RigData rig = shot->rig;
    bool widths = false;
    for (const PlantGroup& g : rig.groups) widths = widths || g.thickness_from_image;
    if (widths && rig.bone_width_px.empty()) rig.bone_width_px = measure_bone_widths(rig, *stack);
    PlantOptions opt;
    opt.solver = shot->solver;
    opt.base_inertia = shot->base_inertia;
    opt.error_px = shot->error_px;
    Result<Motion> motion = bake_plant(rig, shot->wind, shot->period, shot->fps, shot->pixels_per_metre, opt);
    if (!motion) return motion.error();
    return export_scene_from_shot(*shot, *cc, *stack, *cards, &*motion, false);
}

}  // namespace

int main(int argc, char** argv) {
    const std::string shot = argc > 1 ? argv[1] : std::string(DYNTEX_SOURCE_DIR) + "/pipeline_examples/bamboo/bamboo.shot.json";
    const fs::path dir = fs::temp_directory_path() / ("dyntex_bench_export_" + std::to_string(getpid()));
    fs::create_directories(dir);
    // Load OpenImageIO's PNG plugin once (a one-time start-up cost, not an export's).
    { ExportTexture px; px.width = px.height = 1; px.rgba = {0, 0, 0, 0}; (void)encode_png(px); }
    Result<ExportScene> real = real_scene(shot);
    if (!real) {
        std::fprintf(stderr, "%s\n", real.error().to_string().c_str());
        return 1;
    }
    std::printf("{\n  \"command\": \"taskset -c 0 build/bench/bench_export\",\n"
                "  \"note\": \"best of 3 runs each; seconds: wall; cpu_seconds: this thread's user+system CPU (steadier on a shared machine); "
                "pointcache_text_only: the pointcache text into a sink that drops it (no file I/O)\",\n"
                "  \"shot\": \"%s\",\n", fs::path(shot).filename().c_str());
    int failed = run_cases("real", *real, dir);
    std::printf(",\n");
    // 20 culms x 10 segments x (1 + 4 branch bones) = 1,000 joints; 10 s at 24 fps = 240 frames.
    failed += run_cases("synthetic", export_fixture::bamboo_scene(20, 10, 4, 10.0, 24.0), dir);
    std::printf(",\n  \"target_seconds\": 1.0\n}\n");
    fs::remove_all(dir);
    return failed;
}
