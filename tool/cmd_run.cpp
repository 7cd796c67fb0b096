// dyntex run SHOT: the whole job from one shot file, as a list of named, timed stages —
// load (shot, colour, layers, card meshes) -> bake -> motion file -> EXR plates -> glTF -> USD.
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <iomanip>
#include <sstream>

#include "command.hpp"
#include "dyntex/formats/export_scene.hpp"
#include "dyntex/formats/motion_json.hpp"
#include "dyntex/formats/shot_json.hpp"
#include "shot_scene.hpp"
#include "stages.hpp"

namespace dyntex::tool {

namespace {

namespace fs = std::filesystem;

struct RunArgs {
    std::string shot, output_dir, ocio_config;
    bool no_plates = false, no_gltf = false, no_usd = false;
    /// The plates' options, as render's (--frames, --preview, --cryptomatte, ...): handed to
    /// render_stage() with the plate pattern filled in. Its preview flags add to the shot's there.
    RenderRequest plates;
};

// Times a stage into the profile that --stats prints.
class Profile {
public:
    explicit Profile(const GlobalOptions& g) : g_(g) {}
    Status stage(const std::string& name, const std::function<Status()>& work) {
        const auto start = std::chrono::steady_clock::now();
        Status s = work();
        const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        rows_.emplace_back(name, seconds);
        return s;
    }
    void print() const {
        if (!g_.stats) return;
        double total = 0;
        for (const auto& [name, s] : rows_) total += s;
        std::ostringstream out;
        out << std::fixed << std::setprecision(3) << "stages (s):";
        for (const auto& [name, s] : rows_) out << "  " << name << " " << s;
        out << "  total " << total;
        info(g_, out.str());
    }

private:
    const GlobalOptions& g_;
    std::vector<std::pair<std::string, double>> rows_;
};

int run_shot(const RunArgs& a, const GlobalOptions& g) {
    Profile profile(g);
    ShotScene scene;
    if (Status s = profile.stage("load", [&]() -> Status {
            auto loaded = load_shot_scene(g, a.shot, a.ocio_config);
            if (!loaded) return loaded.error();
            scene = std::move(loaded.value());
            scene_notes(g, scene);
            return {};
        });
        !s)
        return report(s.error());
    ShotData& shot = scene.shot;
    // The plates' options, and the previews' display, view and looks, before the bake, so a typo
    // costs nothing and writes no motion file (render checks them again).
    if (!a.no_plates) {
        if (Status st = plate_request_usable(shot, scene.colour, a.plates); !st) return report(st.error());
        if (wants_previews(shot, a.plates))
            if (auto pl = preview_look(shot, scene.colour, a.plates, {}); !pl) return report(pl.error());
    }
    if (!a.output_dir.empty()) shot.outputs.directory = fs::absolute(a.output_dir).lexically_normal().string();
    const fs::path dir(shot.outputs.directory);
    auto output = [&](const std::string& pattern) { return (dir / expand_output_name(pattern, shot)).string(); };

    BakeOutcome baked;
    if (Status s = profile.stage("bake", [&]() -> Status {
            auto b = bake_stage(shot, BakeRequest{}, g);
            if (!b) return b.error();
            baked = std::move(b.value());
            return {};
        });
        !s)
        return report(s.error());

    const std::string motion_path = output(shot.outputs.motion);
    if (Status s = profile.stage("motion", [&] { return write_motion(motion_path, baked.motion, shot.rig, baked.facts); }); !s)
        return report(s.error());
    info(g, "wrote " + motion_path);

    if (!a.no_plates && !shot.outputs.plates.empty()) {
        RenderRequest req = a.plates;
        req.pattern = output(shot.outputs.plates);
        if (Status s = profile.stage("plates", [&] { return render_stage(scene, baked.motion, req, g); }); !s)
            return report(s.error());
    }
    const bool gltf = !a.no_gltf && !shot.outputs.gltf.empty(), usd = !a.no_usd && !shot.outputs.usd.empty();
    ExportScene exported;  // built once (layer textures to sRGB) for both exports
    if (gltf || usd) {
        if (Status s = profile.stage("export_scene", [&]() -> Status {
                auto e = export_scene_from_shot(shot, scene.colour, scene.stack, scene.cards, &baked.motion, false);
                if (!e) return e.error();
                exported = std::move(e.value());
                layer_notes(g, shot.layers_path, exported.notes);
                return {};
            });
            !s)
            return report(s.error());
    }
    if (gltf) {
        ExportRequest req;
        req.output = output(shot.outputs.gltf);
        if (Status s = profile.stage("gltf", [&] { return export_stage(exported, req, g); }); !s) return report(s.error());
    }
    if (usd) {
        ExportRequest req;
        req.output = output(shot.outputs.usd);
        if (Status s = profile.stage("usd", [&] { return export_stage(exported, req, g); }); !s) return report(s.error());
    }
    profile.print();
    info(g, "run: " + shot.name + " done in " + dir.string());
    return 0;
}

}  // namespace

void add_run_command(CLI::App& app, GlobalOptions& g) {
    auto* cmd = app.add_subcommand("run", "the whole job from one shot file: bake, motion file, EXR plates, glTF and USD");
    add_set_option(cmd, g);
    cmd->get_option("--set")->group("Shot");
    auto a = std::make_shared<RunArgs>();
    cmd->add_option("shot", a->shot, "the shot file (*.shot.json)")->required();
    cmd->add_option("--output-dir", a->output_dir, "folder for every output (default: the shot's outputs.directory)")->group("Outputs");
    auto* no_plates = cmd->add_flag("--no-plates", a->no_plates, "skip the EXR plates")->group("Outputs");
    cmd->add_flag("--no-gltf", a->no_gltf, "skip the glTF export")->group("Outputs");
    cmd->add_flag("--no-usd", a->no_usd, "skip the USD export")->group("Outputs");
    // The plates' options, as render takes them: they would do nothing without plates, so each is
    // a usage error with --no-plates, not a silent no-op.
    for (const std::string& plate_option : add_plate_options(cmd, a->plates)) cmd->get_option(plate_option)->excludes(no_plates);
    cmd->add_option("--ocio-config", a->ocio_config, "OpenColorIO config (default: the shot's, $OCIO, then dyntex's own)")
        ->group("Colour");
    cmd->callback([a, &g] { exit_status() = run_shot(*a, g); });
}

}  // namespace dyntex::tool
