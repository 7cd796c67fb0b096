// dyntex export SHOT --motion X.motion.json -o out.glb|out.gltf|out.usda [--rest] [--usd-mode skel|pointcache]
// Glue only: shot + layers + card meshes + motion -> ExportScene -> the glTF or USD writer.
#include <algorithm>
#include <filesystem>
#include <memory>
#include <optional>

#include "command.hpp"
#include "dyntex/formats/colour.hpp"
#include "dyntex/formats/export_scene.hpp"
#include "dyntex/formats/gltf_writer.hpp"
#include "dyntex/formats/layer_stack_io.hpp"
#include "dyntex/formats/motion_json.hpp"
#include "dyntex/formats/shot_json.hpp"
#include "dyntex/formats/usd_writer.hpp"
#include "dyntex/rig/regions.hpp"
#include "shot_scene.hpp"
#include "stages.hpp"

namespace dyntex::tool {
namespace {

struct ExportArgs {
    std::string shot, motion, output, usd_mode = "skel", dump_points;
    bool rest = false;
};

Error in_file(Error e, const std::string& file) {
    if (e.file.empty()) e.file = file;
    return e;
}

int run_export(const ExportArgs& a, const GlobalOptions& g) {
    if (a.motion.empty() && !a.rest) return report(Error{"", "--motion", "a motion file is needed (or --rest)", 2});
    const std::string ext = std::filesystem::path(a.output).extension().string();
    if (ext != ".glb" && ext != ".gltf" && ext != ".usda")
        return report(Error{a.output, "", "output must end in .glb, .gltf or .usda", 2});
    auto scene = load_shot_scene(a.shot);
    if (!scene) return report(scene.error());
    std::optional<Motion> motion;
    if (!a.motion.empty()) {
        auto m = read_motion(a.motion);
        if (!m) return report(m.error());
        motion = std::move(*m);
    }
    ExportRequest req;
    req.output = a.output;
    req.rest = a.rest;
    req.usd_mode = a.usd_mode;
    req.dump_points = a.dump_points;
    if (Status st = export_stage(*scene, motion ? &*motion : nullptr, req, g); !st) return report(st.error());
    return 0;
}

}  // namespace

Status export_stage(const ShotScene& scene, const Motion* motion, const ExportRequest& req, const GlobalOptions& g) {
    const ShotData& shot = scene.shot;
    const LayerStack& stack = scene.stack;
    const std::string ext = std::filesystem::path(req.output).extension().string();
    if (ext != ".glb" && ext != ".gltf" && ext != ".usda")
        return Error{req.output, "", "output must end in .glb, .gltf or .usda", 2};

    ExportScene s;
    s.name = shot.name;
    s.rig = shot.rig;
    if (std::string e = build_topology(s.rig); !e.empty()) return Error{shot.shot_file, "rig", e};
    s.meshes = scene.cards.meshes;
    for (const Layer& l : stack.layers) {
        ExportTexture t;
        t.name = l.name;
        t.width = l.image.width;
        t.height = l.image.height;
        t.x = l.x;
        t.y = l.y;
        if (Status st = scene.colour.to_srgb_texture_rgba8(l.image, stack.working_space, t.rgba); !st)
            return in_file(st.error(), shot.layers_path);
        s.layers.push_back(std::move(t));
    }
    s.pixels_per_metre = shot.pixels_per_metre;
    s.fps = shot.fps;
    s.period = shot.period;
    s.start_frame = shot.start_frame;
    s.canvas_width = stack.canvas_width;
    s.canvas_height = stack.canvas_height;
    s.origin_px = {0.5 * stack.canvas_width, shot.ground_y_px >= 0 ? shot.ground_y_px : stack.canvas_height};
    s.rest_only = req.rest;
    if (motion) {
        s.motion = *motion;
        s.period = s.motion.period;
    }
    Status st = ext == ".usda" ? write_usda(s, req.output, req.usd_mode == "pointcache" ? UsdMode::PointCache : UsdMode::Skel)
                               : write_gltf(s, req.output);
    if (!st) return st;
    if (!req.dump_points.empty()) {
        // Test hook: dyntex's own deformed mesh at a few keys across the loop.
        const int n = loop_frames(s);
        std::vector<int> keys = n == 0 ? std::vector<int>{0} : std::vector<int>{0, n / 4, n / 2, (3 * n) / 4 + 1, n - 1, n};
        keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
        if (Status d = write_points_dump(s, keys, req.dump_points); !d) return d;
    }
    info(g, "wrote " + req.output);
    return {};
}

void add_export_command(CLI::App& app, GlobalOptions& g) {
    auto* cmd = app.add_subcommand("export", "Export the rig, card meshes and loop to glTF (.glb/.gltf) or USD (.usda)");
    auto a = std::make_shared<ExportArgs>();
    cmd->add_option("shot", a->shot, "the shot file")->required();
    cmd->add_option("--motion", a->motion, "baked motion (dyntex bake)")->check(CLI::ExistingFile);
    cmd->add_option("-o,--output", a->output, "out.glb, out.gltf (+ .bin, PNGs) or out.usda (+ PNGs)")->required();
    cmd->add_flag("--rest", a->rest, "the rig at rest without animation (for re-rigging elsewhere)");
    cmd->add_option("--usd-mode", a->usd_mode, "skel: UsdSkel skeleton + animation; pointcache: time-sampled points")
        ->check(CLI::IsMember({"skel", "pointcache"}));
    cmd->add_option("--dump-points", a->dump_points, "")->group("");  // hidden: test hook
    cmd->callback([a, &g] { exit_status() = run_export(*a, g); });
}

}  // namespace dyntex::tool
