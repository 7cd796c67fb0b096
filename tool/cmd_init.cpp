// dyntex init PAINTING.psd|layers.json|layers.exr -o X.shot.json: the shortest way from a painting to a
// moving picture — a shot with the layers, an automatic rig (plant defaults per layer from its
// name) and a gentle wind, ready for `dyntex run`. Says which layers it skipped and why.
#include <cstdio>
#include <filesystem>

#include <nlohmann/json.hpp>

#include "command.hpp"
#include "dyntex/formats/atomic_file.hpp"
#include "dyntex/formats/colour.hpp"
#include "dyntex/formats/layer_stack_io.hpp"
#include "dyntex/formats/shot_json.hpp"
#include "dyntex/plant/branches.hpp"
#include "dyntex/plant/plant.hpp"
#include "dyntex/rig/auto_skeleton.hpp"
#include "dyntex/rig/regions.hpp"

namespace dyntex::tool {

namespace {

namespace fs = std::filesystem;

struct InitArgs {
    std::string input, output;
    double bone_length = 24;
    double wind_speed = 2;  ///< m/s
    double height_m = 2;    ///< m the canvas's height shows (sets the scale)
    double period = 10;     ///< s, the loop
    double fps = 24;
    int start_frame = 1001;
};

std::string ends_stripped(std::string s, const std::string& suffix) {
    if (s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0) s.resize(s.size() - suffix.size());
    return s;
}

int run_init(const InitArgs& a, const GlobalOptions& g) {
    if (a.output.empty()) return report(Error{"", "", "-o X.shot.json is required", 2});
    const fs::path shot_path = fs::absolute(a.output);
    const fs::path dir = shot_path.parent_path();
    const std::string stem = ends_stripped(ends_stripped(shot_path.filename().string(), ".json"), ".shot");
    // The shot's name (its outputs' names) from the file's: made one when the file's is not
    // (is_shot_name(): "my shot" -> "my_shot"), before the rig is made.
    const std::string name = shot_name_from(stem);
    if (name.empty()) return report(Error{"", "-o " + a.output, "its file name gives the shot no name: name it X.shot.json", 2});
    const std::string ext = lower_extension(a.input);
    const bool psd = ext == ".psd" || ext == ".psb", exr = ext == ".exr";
    if (!psd && !exr && ext != ".json")
        return report(Error{a.input, "", "not a painting: expected a .psd, a layers manifest (.json) or a multi-part .exr (a part a layer)", 1});
    auto cc = ColourConfig::load("");
    if (!cc) return report(cc.error());
    LayerReadOptions ro;
    ro.check_flattened = true;  // say now if the layers will not look like the painting
    auto stack = psd ? read_psd(a.input, *cc, ro) : exr ? read_multipart_exr(a.input, *cc, ro) : read_layer_manifest(a.input, *cc, ro);
    if (!stack) return report(stack.error());
    layer_notes(g, a.input, stack->notes);

    AutoSkeletonOptions ao;
    ao.bone_length_px = a.bone_length;
    std::vector<AutoSkeletonLayerReport> rep;
    auto rig = auto_skeleton(*stack, ao, &rep);
    for (const auto& r : rep)
        if (!r.rigged) info(g, "layer '" + r.layer + "': skipped: " + r.skipped_because);
    if (!rig) { Error e = rig.error(); e.file = a.input; return report(e); }
    std::vector<LayerRegionReport> reg;
    auto cards = build_cards(*rig, *stack, RegionOptions{}, &reg);
    if (!cards) { Error e = cards.error(); e.file = a.input; return report(e); }
    crossing_notes(g, reg);
    // Each group names its representative (the longest branch, the default) in the rig file, so
    // the artist sees which branch f0, tau0 and A0 describe and can pick another.
    {
        const std::vector<Branch> branches = extract_branches(*rig);
        for (std::size_t gi = 0; gi < rig->groups.size(); ++gi)
            if (const int rb = representative_branch(*rig, branches, static_cast<int>(gi)); rb >= 0)
                rig->groups[gi].representative_bone = branches[static_cast<std::size_t>(rb)].bones.front();
    }
    for (const auto& r : reg)
        if (r.bones > 0)
        {
            char cov[32];
            std::snprintf(cov, sizeof cov, "%.2f%%", 100.0 * r.coverage);
            info(g, "layer '" + r.layer + "': " + count(r.bones, "bone", "bones") + ", " +
                        count(r.branches, "branch", "branches") + ", coverage " + cov);
        }

    // Ground: the lowest rig root (strokes rooted on the ground line).
    double ground = -1;
    for (int n : rig->roots) ground = std::max(ground, rig->nodes[static_cast<std::size_t>(n)].pos.y);

    if (name != stem) info(g, "shot name '" + name + "' (from the file name '" + stem + "', which cannot be one)");
    const fs::path rig_path = dir / (stem + ".rig.json");
    const std::string layers_rel = fs::relative(fs::absolute(a.input), dir).generic_string();

    nlohmann::ordered_json shot;
    shot["schema"] = "dyntex.shot";
    shot["version"] = 1;
    shot["name"] = name;
    shot["layers"] = {{psd ? "psd" : exr ? "exr" : "manifest", layers_rel}};
    shot["background"] = {{"transparent", true}};
    // The scale from how tall the picture is (--height-m; without it, about 2 m): the sway is
    // relative (A0), so only the wind's correlation length and gust sizes notice it.
    const double ppm = stack->canvas_height / a.height_m;
    if (!(ppm >= 0.01 && ppm <= 1e6)) {  // the shot schema's range
        char why[160];
        std::snprintf(why, sizeof why, "gives %.3g px/m for a picture %d px tall; the scale must be 0.01 to a million px/m", ppm,
                      stack->canvas_height);
        char opt[48];
        std::snprintf(opt, sizeof opt, "--height-m %g", a.height_m);
        return report(Error{"", opt, why, 2});
    }
    nlohmann::ordered_json scale{{"pixels_per_metre", ppm}};
    if (ground >= 0) scale["ground_y"] = ground;
    shot["scale"] = scale;
    shot["rig"] = rig_path.filename().string();
    shot["dynamics"] = "plant";
    shot["wind"] = {{"type", "stochastic"}, {"mean_speed", a.wind_speed}, {"direction", 0}, {"turbulence", 0.3},
                    {"spectrum", {{"type", "kaimal"}, {"cutoff_hz", 0.2}, {"max_hz", 6}}},
                    {"correlation_length", 2}, {"direction_spread", 15}, {"seed", 1}, {"air_density", 1.2}};
    shot["loop"] = {{"period", a.period}, {"fps", a.fps}, {"start_frame", a.start_frame}};
    const Status valid = validate_against_schema(nlohmann::json::parse(shot.dump()), "shot", shot_path.string());
    if (!valid) return report(valid.error());

    if (Status st = make_parent_dirs(shot_path.string()); !st) return report(st.error());
    if (Status st = write_rig(rig_path.string(), *rig); !st) return report(st.error());
    if (Status st = write_file_atomic(shot_path.string(), shot.dump(2) + "\n"); !st) {
        std::error_code ec;
        fs::remove(rig_path, ec);  // nothing half-written
        return report(st.error());
    }
    info(g, "wrote " + shot_path.string() + " and " + rig_path.string() + " (" +
                    count(static_cast<long>(rig->bones.size()), "bone", "bones") + "); next: dyntex run " + a.output);
    return 0;
}

}  // namespace

void add_init_command(CLI::App& app, GlobalOptions& g) {
    auto a = std::make_shared<InitArgs>();
    auto* cmd = app.add_subcommand("init", "make a shot (layers, automatic rig, plant defaults, gentle wind) from a painting");
    cmd->add_option("painting", a->input, "PAINTING.psd, a layers manifest .json or a multi-part .exr (a part a layer)")->required();
    cmd->add_option("-o,--output", a->output, "X.shot.json to write (the rig goes beside it as X.rig.json)")->required();
    cmd->add_option("--bone-length", a->bone_length, "px, target bone length")->check(number_in(0, 10000, true));
    cmd->add_option("--wind", a->wind_speed, "m/s, mean wind speed")->check(number_in(0, 100));
    cmd->add_option("--height-m", a->height_m, "m, how tall the picture is in the scene (sets the scale; default 2)")
        ->check(number_in(0, 1e6, true));
    cmd->add_option("--period", a->period, "s, the loop's length (default 10)")->check(number_in(0, 3600, true));
    cmd->add_option("--fps", a->fps, "frames per second (default 24)")->check(number_in(0, 1000, true));
    cmd->add_option("--start-frame", a->start_frame, "the first plate's frame number (default 1001)")
        ->check(CLI::Range(-1000000, 100000000));
    cmd->callback([a, &g] { exit_status() = run_init(*a, g); });
}

}  // namespace dyntex::tool
