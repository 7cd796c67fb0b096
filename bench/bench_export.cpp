// Export speed: a bamboo-sized rig (~1,000 joints, 240-frame loop, one 1920x1080 layer texture):
// each of glb, gltf, usda (UsdSkel) and usda (pointcache), on one core. Target: < 1 s each.
// Prints JSON.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <unistd.h>

#include "../tests/formats/gltf_synthetic_scene.hpp"
#include "dyntex/formats/gltf_writer.hpp"
#include "dyntex/formats/usd_writer.hpp"

using namespace dyntex;
namespace fs = std::filesystem;

int main() {
    // 20 culms x 10 segments x (1 + 4 branch bones) = 1,000 joints; 10 s at 24 fps = 240 frames.
    const ExportScene s = export_fixture::bamboo_scene(20, 10, 4, 10.0, 24.0);
    const fs::path dir = fs::temp_directory_path() / ("dyntex_bench_export_" + std::to_string(getpid()));
    fs::create_directories(dir);
    // Load OpenImageIO's PNG plugin once (a one-time start-up cost, not an export's).
    { ExportTexture px; px.width = px.height = 1; px.rgba = {0, 0, 0, 0}; (void)encode_png(px); }
    std::size_t verts = 0;
    for (const auto& m : s.meshes) verts += m.vertices.size();
    std::printf("{\n  \"scene\": {\"joints\": %zu, \"frames\": %d, \"vertices\": %zu, \"texture\": \"%dx%d\"},\n",
                s.rig.bones.size(), loop_frames(s), verts, s.layers[0].width, s.layers[0].height);
    struct Case { const char* name; const char* file; int usd; };
    const Case cases[] = {{"glb", "bamboo.glb", -1}, {"gltf", "bamboo.gltf", -1},
                          {"usda_skel", "bamboo.usda", 0}, {"usda_pointcache", "bamboo_pc.usda", 1}};
    int failed = 0;
    std::printf("  \"seconds\": {");
    for (std::size_t i = 0; i < 4; ++i) {
        const Case& c = cases[i];
        const std::string path = (dir / c.file).string();
        const auto t0 = std::chrono::steady_clock::now();
        const Status st = c.usd < 0 ? write_gltf(s, path) : write_usda(s, path, c.usd ? UsdMode::PointCache : UsdMode::Skel);
        const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        if (!st) { std::fprintf(stderr, "%s\n", st.error().to_string().c_str()); ++failed; }
        std::printf("%s\"%s\": %.3f", i ? ", " : "", c.name, sec);
    }
    std::printf("},\n  \"bytes\": {");
    for (std::size_t i = 0; i < 4; ++i)
        std::printf("%s\"%s\": %ju", i ? ", " : "", cases[i].name, static_cast<std::uintmax_t>(fs::file_size(dir / cases[i].file)));
    std::printf("},\n  \"target_seconds\": 1.0\n}\n");
    fs::remove_all(dir);
    return failed;
}
