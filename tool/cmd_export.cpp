// dyntex export SHOT --motion X.motion.json -o out.glb|out.gltf|out.usda|out.usdz [--rest] [--usd-mode skel|pointcache]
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
#include "dyntex/formats/shot_json.hpp"
#include "dyntex/formats/usd_writer.hpp"
#include "dyntex/formats/atomic_file.hpp"
#include "dyntex/rig/regions.hpp"
#include "shot_scene.hpp"
#include "stages.hpp"

namespace dyntex::tool {
namespace {

struct ExportArgs {
    std::string shot, motion, output, usd_mode, dump_points;  // usd_mode "": skel, not asked for
    bool rest = false;
};

Status check_export_extension(const std::string& output) {
    const std::string ext = lower_extension(output);
    if (ext != ".glb" && ext != ".gltf" && ext != ".usda" && ext != ".usdz")
        return Error{output, "", "output must end in .glb, .gltf, .usda or .usdz", 2};
    return {};
}

int run_export(const ExportArgs& a, const GlobalOptions& g) {
    if (Status st = check_export_extension(a.output); !st) return report(st.error());
    // The mode is the USD writer's: asked for with a glTF output it would do nothing, so say so.
    if (const std::string ext = lower_extension(a.output); !a.usd_mode.empty() && ext != ".usda" && ext != ".usdz")
        return report(Error{"", "--usd-mode " + a.usd_mode, "applies to a USD export (.usda, .usdz), not " + a.output, 2});
    Result<std::string> path = a.rest ? Result<std::string>(std::string()) : motion_to_read(a.motion, a.shot, g);
    if (!path) return report(path.error());
    auto scene = load_shot_scene(g, a.shot);
    if (!scene) return report(scene.error());
    scene_notes(g, *scene);
    std::optional<Motion> motion;
    if (!a.rest) {
        auto m = load_motion_for(*path, scene->shot.rig);
        if (!m) return report(m.error());
        if (const std::string note = motion_loop_note(*m, scene->shot, *path); !note.empty()) info(g, "note: " + note);
        motion = std::move(*m);
    }
    ExportRequest req;
    req.output = a.output;
    req.rest = a.rest;
    req.usd_mode = a.usd_mode.empty() ? "skel" : a.usd_mode;
    req.dump_points = a.dump_points;
    if (Status st = export_stage(*scene, motion ? &*motion : nullptr, req, g); !st) return report(st.error());
    return 0;
}

}  // namespace

Status export_stage(const ShotScene& scene, const Motion* motion, const ExportRequest& req, const GlobalOptions& g) {
    if (Status st = check_export_extension(req.output); !st) return st;
    Result<ExportScene> built = export_scene_from_shot(scene.shot, scene.colour, scene.stack, scene.cards, motion, req.rest);
    if (!built) return built.error();
    layer_notes(g, scene.shot.layers_path, built->notes);
    return export_stage(built.value(), req, g);
}

Status export_stage(const ExportScene& s, const ExportRequest& req, const GlobalOptions& g) {
    if (Status st = check_export_extension(req.output); !st) return st;
    const std::string ext = lower_extension(req.output);
    const bool usd = ext == ".usda" || ext == ".usdz";
    // An interrupted export's temporaries (hidden, beside the output) are cleared.
    if (const int stale = remove_stale_temporaries(req.output); stale > 0)
        info(g, "export: removed " + count(stale, "temporary an interrupted export left", "temporaries an interrupted export left"));
    Status st = usd ? write_usda(s, req.output, req.usd_mode == "pointcache" ? UsdMode::PointCache : UsdMode::Skel)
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
    auto* cmd = app.add_subcommand("export", "export the rig, card meshes and loop to glTF (.glb/.gltf) or USD (.usda/.usdz)");
    add_set_option(cmd, g);
    auto a = std::make_shared<ExportArgs>();
    cmd->add_option("shot", a->shot, "the shot file")->required();
    auto* motion_opt = cmd->add_option("--motion", a->motion,
                                       "motion file (*.motion.json) from dyntex bake (default: the shot's outputs.motion, where bake writes it)")->check(CLI::ExistingFile);
    cmd->add_option("-o,--output", a->output, "out.glb, out.gltf (+ .bin, PNGs), out.usda (+ PNGs) or out.usdz (one package)")->required();
    cmd->add_flag("--rest", a->rest, "the rig at rest without animation (for re-rigging elsewhere)")->excludes(motion_opt);
    cmd->add_option("--usd-mode", a->usd_mode, "with a USD output: skel (default), UsdSkel skeleton + animation; pointcache: time-sampled points")
        ->check(CLI::IsMember({"skel", "pointcache"}));
    cmd->add_option("--dump-points", a->dump_points, "")->group("");  // hidden: test hook
    cmd->callback([a, &g] { exit_status() = run_export(*a, g); });
}

}  // namespace dyntex::tool
