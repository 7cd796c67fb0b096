// dyntex rig SHOT [--auto] -o X.rig.json: the skeleton (the shot's, or built from the layers) and
// its image regions, with a per-layer report (bones, branches, coverage, time).
#include <cstdio>
#include <iostream>

#include <nlohmann/json.hpp>

#include "command.hpp"
#include "dyntex/formats/colour.hpp"
#include "dyntex/formats/export_scene.hpp"
#include "dyntex/formats/layer_stack_io.hpp"
#include "dyntex/formats/plate_writer.hpp"
#include "dyntex/formats/shot_json.hpp"
#include "dyntex/rig/auto_skeleton.hpp"
#include "dyntex/rig/regions.hpp"
#include "shot_scene.hpp"

namespace dyntex::tool {

namespace {

struct RigArgs {
    std::string shot, output, regions_png;
    bool automatic = false, json = false;
    double bone_length = 24, spur = 8;
};

int run_rig(const RigArgs& a, const GlobalOptions& g) {
    auto shot = load_shot_with_set(g, a.shot);
    if (!shot) return report(shot.error());
    auto cc = ColourConfig::load(shot->ocio_config);
    if (!cc) return report(cc.error());
    auto stack = load_layer_stack(*shot, *cc);
    if (!stack) return report(stack.error());
    layer_notes(g, shot->layers_path, stack->notes);
    RigData rig = shot->rig;
    std::vector<AutoSkeletonLayerReport> auto_rep;
    if (a.automatic) {
        AutoSkeletonOptions ao;
        ao.bone_length_px = a.bone_length;
        ao.spur_px = a.spur;
        ao.ground_y_px = shot->ground_y_px;
        auto r = auto_skeleton(*stack, ao, &auto_rep);
        if (!r) { Error e = r.error(); e.file = shot->layers_path; return report(e); }
        rig = std::move(*r);
    }
    std::vector<LayerRegionReport> rep;
    auto maps = compute_regions(rig, *stack, RegionOptions{}, &rep);
    if (!maps) { Error e = maps.error(); if (e.file.empty()) e.file = shot->shot_file; return report(e); }
    auto cards = build_cards(rig, *stack, RegionOptions{}, *maps);
    if (!cards) { Error e = cards.error(); if (e.file.empty()) e.file = shot->shot_file; return report(e); }
    if (!a.regions_png.empty()) {
        // One picture per rigged layer: DIR/<layer>.regions.png, the layer image's size, the
        // layer's name made an identifier (as the export names its meshes), unique.
        std::vector<std::string> taken;
        for (const RegionMap& m : *maps) {
            if (m.bone.empty()) continue;
            const std::string name = sanitise_identifier(stack->layers[static_cast<std::size_t>(m.layer)].name, taken);
            const std::string path = a.regions_png + "/" + name + ".regions.png";
            const Status st = write_preview_png(path, m.width, m.height, region_map_rgba8(m));
            if (!st) return report(st.error());
            info(g, "wrote " + path);
        }
    }
    if (!a.output.empty()) {
        const Status st = write_rig(a.output, rig);
        if (!st) return report(st.error());
    }
    if (a.json) {
        nlohmann::ordered_json out;
        out["bones"] = rig.bones.size();
        out["nodes"] = rig.nodes.size();
        out["layers"] = nlohmann::ordered_json::array();
        for (std::size_t i = 0; i < rep.size(); ++i) {
            nlohmann::ordered_json l{{"layer", rep[i].layer}, {"bones", rep[i].bones}, {"branches", rep[i].branches},
                                     {"opaque_pixels", rep[i].opaque_pixels}, {"covered_pixels", rep[i].covered_pixels},
                                     {"coverage", rep[i].coverage}, {"region_pixels", rep[i].region_pixels},
                                     {"crossing_pixels", rep[i].crossing_pixels},
                                     {"seconds", rep[i].seconds}};
            if (i < auto_rep.size() && !auto_rep[i].rigged) l["skipped_because"] = auto_rep[i].skipped_because;
            out["layers"].push_back(l);
        }
        if (!a.output.empty()) out["rig"] = a.output;
        std::cout << out.dump(2) << "\n";
    } else {
        // regions: the share of the paint inside its bones' regions (the rest took the nearest bone).
        std::printf("%-24s %6s %8s %9s %9s %9s %9s\n", "layer", "bones", "branches", "coverage", "regions", "crossing", "time_ms");
        for (std::size_t i = 0; i < rep.size(); ++i) {
            char in_regions[16] = "        -";  // a layer without bones has no regions
            if (rep[i].bones > 0 && rep[i].opaque_pixels > 0)
                std::snprintf(in_regions, sizeof in_regions, "%8.2f%%",
                              100.0 * static_cast<double>(rep[i].region_pixels) / static_cast<double>(rep[i].opaque_pixels));
            std::printf("%-24s %6d %8d %8.2f%% %s %8.2f%% %9.2f", rep[i].layer.c_str(), rep[i].bones, rep[i].branches,
                        100.0 * rep[i].coverage, in_regions, 100.0 * rep[i].crossing_share(), 1e3 * rep[i].seconds);
            if (i < auto_rep.size() && !auto_rep[i].rigged) std::printf("   (not rigged: %s)", auto_rep[i].skipped_because.c_str());
            std::printf("\n");
        }
        if (!a.output.empty()) info(g, "wrote " + a.output);
    }
    crossing_notes(g, rep);
    if (!a.automatic)
        if (std::string note = rig_fit_note(*shot, *stack, rep); !note.empty()) layer_notes(g, rig_file(*shot), {note});
    return 0;
}

}  // namespace

void add_rig_command(CLI::App& app, GlobalOptions& g) {
    auto a = std::make_shared<RigArgs>();
    auto* cmd = app.add_subcommand("rig", "build the image regions of a shot's rig (or a rig from its layers with --auto) and report them");
    add_set_option(cmd, g);
    cmd->add_option("shot", a->shot, "X.shot.json")->required();
    auto* auto_flag = cmd->add_flag("--auto", a->automatic, "build the skeleton from the layers by thinning");
    cmd->add_option("-o,--output", a->output, "write the rig to this X.rig.json");
    cmd->add_option("--regions-png", a->regions_png,
                    "write each rigged layer's regions as DIR/<layer>.regions.png (a colour per bone; nearest-fill pixels darker; the layer name as an identifier)");
    cmd->add_flag("--json", a->json, "print the report as JSON");
    // Both shape the skeleton --auto builds: without it the shot's own rig is used, and they would do nothing.
    cmd->add_option("--bone-length", a->bone_length, "px, target bone length for --auto")
        ->check(number_in(0, 10000, true))
        ->needs(auto_flag);
    cmd->add_option("--spur", a->spur, "px, prune end branches shorter than this (--auto)")->check(number_in(0, 10000))->needs(auto_flag);
    cmd->callback([a, &g] { exit_status() = run_rig(*a, g); });
}

}  // namespace dyntex::tool
