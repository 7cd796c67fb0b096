// dyntex inspect SHOT: what a shot will do, without doing it — layers, bones, groups, outputs.
#include <cmath>
#include <cstdio>
#include <iostream>

#include <nlohmann/json.hpp>

#include "command.hpp"
#include "dyntex/formats/atomic_file.hpp"
#include "dyntex/formats/colour.hpp"
#include "dyntex/formats/layer_stack_io.hpp"
#include "dyntex/formats/plate_writer.hpp"
#include "dyntex/formats/shot_json.hpp"
#include "dyntex/plant/branches.hpp"
#include "dyntex/plant/plant.hpp"
#include "dyntex/walk/walk.hpp"
#include "shot_scene.hpp"

namespace dyntex::tool {

namespace {

const char* dynamics_name(Dynamics d) {
    switch (d) {
        case Dynamics::Plant: return "plant";
        case Dynamics::Walk: return "walk";
        case Dynamics::Rest: return "rest";
    }
    return "?";
}

// A plate: what it says about itself (parts, channels, time code, ID mattes, what made it), for
// checking a delivery without reading exrheader's every attribute.
int inspect_plate(const std::string& path, bool as_json) {
    Result<PlateInfo> r = read_plate_info(path);
    if (!r) return report(r.error());
    const PlateInfo& p = r.value();
    auto box = [](const std::array<int, 4>& b) { return nlohmann::ordered_json::array({b[0], b[1], b[2], b[3]}); };
    nlohmann::ordered_json out;
    out["plate"] = path;
    if (p.frame) out["frame"] = *p.frame;
    out["display_window"] = box(p.display_window);
    out["fps"] = p.fps;
    if (!p.timecode.empty()) out["timecode"] = p.timecode;
    if (p.shutter)
        out["motion_blur"] = {{"shutter_angle", p.shutter->angle}, {"shutter_offset", p.shutter->offset},
                              {"shutter_samples", p.shutter->samples}, {"exposure_s", p.exp_time}};
    out["colour_space"] = p.colour_space;
    out["compression"] = p.compression;
    out["aces_container"] = p.aces_container;
    out["software"] = p.software;
    if (!p.render_key.empty()) out["render_key"] = p.render_key;
    out["parts"] = nlohmann::ordered_json::array();
    for (const PlateInfo::Part& part : p.parts) {
        nlohmann::ordered_json j = {{"name", part.name}, {"data_window", box(part.data_window)}, {"channels", part.channels}};
        if (!part.layer.empty()) j["layer"] = part.layer;
        if (!part.group.empty()) j["group"] = part.group;
        if (!part.blend.empty()) j["blend"] = part.blend;
        out["parts"].push_back(j);
    }
    out["id_mattes"] = nlohmann::ordered_json::array();
    for (const PlateInfo::IdMattes& m : p.id_mattes)
        out["id_mattes"].push_back({{"type", m.type}, {"ranks", m.ranks}, {"names", m.names}});
    if (as_json) {
        std::cout << out.dump(2) << "\n";
        return 0;
    }
    const int w = p.display_window[2] - p.display_window[0] + 1, h = p.display_window[3] - p.display_window[1] + 1;
    std::cout << "plate    " << path << (p.frame ? ": frame " + std::to_string(*p.frame) : std::string()) << ", " << w << " x " << h
              << " px, " << (p.colour_space.empty() ? std::string("no colour space") : p.colour_space) << ", " << p.compression
              << (p.aces_container ? ", an ACES container (SMPTE ST 2065-4)" : "") << "\n";
    if (p.fps > 0) std::cout << "time     " << figure(p.fps, 6) << " fps" << (p.timecode.empty() ? "" : ", time code " + p.timecode) << "\n";
    if (p.shutter)
        std::cout << "blur     " << shutter_phrase(p.shutter->angle, p.shutter->offset, p.shutter->samples)
                  << (p.exp_time > 0 ? ", exposure " + figure(p.exp_time, 4) + " s" : "") << "\n";
    std::cout << "parts    " << p.parts.size() << "\n";
    for (const PlateInfo::Part& part : p.parts) {
        std::cout << "  " << (part.name.empty() ? std::string("(single part)") : part.name) << ": " << part.channels.size()
                  << " channels, data window (" << part.data_window[0] << ", " << part.data_window[1] << ") - ("
                  << part.data_window[2] << ", " << part.data_window[3] << ")";
        if (!part.layer.empty()) std::cout << ", layer '" << part.layer << "'";
        if (!part.group.empty()) std::cout << ", group " << part.group;
        if (!part.blend.empty()) std::cout << ", " << part.blend;
        std::cout << "\n";
    }
    for (const PlateInfo::IdMattes& m : p.id_mattes) {
        std::string names;
        for (const std::string& n : m.names) names += (names.empty() ? "" : ", ") + n;
        std::cout << "ID mattes Cryptomatte " << m.type << ", " << m.ranks << " ranks: " << names << "\n";
    }
    if (!p.software.empty() || !p.render_key.empty())
        std::cout << "made by  " << p.software << (p.render_key.empty() ? "" : ", render key " + p.render_key) << "\n";
    return 0;
}

int inspect(const GlobalOptions& opts, const std::string& shot_path, const std::string& motion_path, bool as_json,
            bool skip_layers) {
    auto shot = load_shot_with_set(opts, shot_path);
    if (!shot) return report(shot.error());
    const RigData& rig = shot->rig;

    nlohmann::ordered_json out;
    out["shot"] = shot->shot_file;
    if (!shot->overrides.empty()) out["set"] = shot->overrides;
    out["name"] = shot->name;
    out["dynamics"] = dynamics_name(shot->dynamics);
    out["layers_file"] = shot->layers_path;
    if (!skip_layers) {
        auto cc = ColourConfig::load(shot->ocio_config);
        if (!cc) return report(cc.error());
        if (Status st = check_shot_spaces(*shot, *cc); !st) return report(st.error());
        if (shot->outputs.preview || shot->outputs.preview_gif)
            if (Status st = check_shot_previews(*shot, *cc); !st) return report(st.error());
        auto stack = load_layer_stack(*shot, *cc, /*check_flattened=*/true);
        if (!stack) return report(stack.error());
        out["canvas"] = {stack->canvas_width, stack->canvas_height};
        out["notes"] = stack->notes;  // what the layer reader skipped or approximated
        out["working_space"] = stack->working_space;
        const std::vector<int> rig_layer = match_layers(rig, *stack);
        std::vector<int> bones_on(stack->layers.size(), 0);
        for (const Bone& b : rig.bones)
            if (b.layer >= 0 && b.layer < static_cast<int>(rig_layer.size()) && rig_layer[b.layer] >= 0) ++bones_on[rig_layer[b.layer]];
        if (Status st = check_rig_fits_layers(*shot, *stack); !st) return report(st.error());
        // Whether the rig follows the painting (its regions' share of the paint), as render says.
        std::vector<LayerRegionReport> regions;
        if (compute_regions(shot->rig, *stack, RegionOptions{}, &regions))
            if (std::string note = rig_fit_note(*shot, *stack, regions); !note.empty())
                out["notes"].push_back(rig_file(*shot) + ": " + note);
        auto& layers = out["layers"] = nlohmann::ordered_json::array();
        for (std::size_t i = 0; i < stack->layers.size(); ++i) {
            const Layer& l = stack->layers[i];
            layers.push_back({{"name", l.name}, {"group", l.group_path}, {"origin", {l.x, l.y}},
                              {"size", {l.image.width, l.image.height}}, {"visible", l.visible},
                              {"opacity", l.opacity}, {"blend", blend_mode_name(l.blend)}, {"bones", bones_on[i]}});
            // A clipping mask; without bones of its own it is drawn on its base's cards.
            if (l.clip_base >= 0 && static_cast<std::size_t>(l.clip_base) < stack->layers.size()) {
                const std::string& base = stack->layers[static_cast<std::size_t>(l.clip_base)].name;
                layers.back()["clipped_to"] = base;
                if (bones_on[i] == 0) layers.back()["moves_with"] = base;
            }
        }
        // Groups that composite as one picture (LayerGroup): faded, or isolated with a mode.
        out["layer_groups"] = layer_groups_json(*stack);
    }
    out["nodes"] = rig.nodes.size();
    out["bones"] = rig.bones.size();
    out["roots"] = rig.roots.size();
    auto& groups = out["groups"] = nlohmann::ordered_json::array();
    // Each group's representative branch, the one f0, tau0 and A0 describe (method.md 3.2).
    const std::vector<Branch> branches = extract_branches(rig);
    for (std::size_t g = 0; g < rig.groups.size(); ++g) {
        const PlantGroup& pg = rig.groups[g];
        long count = 0;
        for (const Bone& b : rig.bones) count += b.group == static_cast<int>(g);
        groups.push_back({{"name", pg.name}, {"bones", count}, {"f0_hz", pg.f0_hz}, {"tau0_s", pg.tau0_s}, {"A0", pg.A0}, {"modes", pg.modes}});
        const int rep = shot->dynamics == Dynamics::Plant ? representative_branch(rig, branches, static_cast<int>(g)) : -1;
        if (rep >= 0)
            groups.back()["representative"] = {
                {"first_bone", rig.bones[static_cast<std::size_t>(branches[static_cast<std::size_t>(rep)].bones.front())].name},
                {"length_px", branches[static_cast<std::size_t>(rep)].length_px},
                {"chosen", pg.representative_bone ? "by the rig" : "the longest branch"}};
    }
    out["loop"] = {{"period_s", shot->period}, {"fps", shot->fps}, {"start_frame", shot->start_frame},
                   {"frames", motion_frame_count(shot->period, shot->fps, true)}};
    // A walk's length follows its path and speed, not the loop: plan it (the walk simulation
    // runs in milliseconds) so the shot says how many plates it makes. A walk that cannot be
    // made is the shot's error here as it would be in bake.
    if (shot->dynamics == Dynamics::Walk) {
        WalkReport rep;
        Result<Motion> walk = simulate_walk(rig, shot->walk, shot->pixels_per_metre, shot->fps, &rep);
        if (!walk) {
            Error e = walk.error();
            if (e.file.empty()) e.file = shot->shot_file;
            return report(e);
        }
        out["walk"] = {{"seconds", walk->period},
                       {"frames", motion_frame_count(walk->period, shot->fps, walk->periodic)},
                       {"loops", walk->periodic},
                       {"footsteps", rep.footsteps.size()},
                       {"step_length_m", rep.step_length_m},
                       {"cadence_hz", rep.cadence_hz},
                       {"speed_m_s", shot->walk.speed}};
    }
    out["colour"] = {{"ocio_config", shot->ocio_config.empty() ? "($OCIO or bundled)" : shot->ocio_config},
                     {"working_space", shot->working_space}, {"output_space", shot->output_space},
                     {"blend", shot->blend_painting ? "painting" : "linear"},
                     {"display", shot->display}, {"view", shot->view}};
    if (!shot->look.empty()) out["colour"]["look"] = shot->look;
    const auto& o = shot->outputs;
    out["outputs"] = {{"directory", o.directory}, {"plates", expand_output_name(o.plates, *shot)},
                      {"motion", expand_output_name(o.motion, *shot)}, {"gltf", expand_output_name(o.gltf, *shot)},
                      {"usd", expand_output_name(o.usd, *shot)}, {"compression", o.compression},
                      {"half", o.half}, {"layer_parts", o.layer_parts}, {"motion_vectors", o.motion_vectors},
                      {"layer_vectors", o.layer_vectors}, {"drop_frame", o.drop_frame}, {"overscan", o.overscan},
                      {"shutter_angle", o.shutter_angle}};
    // Whether the bake is done: render, export and pose read this file without --motion.
    out["outputs"]["motion_baked"] = shot_motion_baked(*shot);
    if (o.shutter_angle > 0) {
        out["outputs"]["shutter_offset"] = o.shutter_offset;
        out["outputs"]["shutter_samples"] = o.shutter_samples;
    }
    const Result<PlateCompression> codec = parse_plate_compression(o.compression);
    const bool dwa = codec && is_dwa(codec.value());
    if (dwa) out["outputs"]["dwa_level"] = o.dwa_level;
    const bool deflates = codec && uses_zip_level(codec.value());
    if (deflates) out["outputs"]["zip_level"] = o.zip_level;
    out["outputs"]["aces_container"] = o.aces_container;
    out["outputs"]["cryptomatte"] = o.cryptomatte;
    if (!o.timecode.empty()) out["outputs"]["timecode"] = o.timecode;
    if (!o.metadata.empty()) out["outputs"]["metadata"] = o.metadata;

    // With --motion: what the motion file is, and whether it drives this shot (as render,
    // export and pose will check; one that does not is the command's error).
    if (!motion_path.empty()) {
        Result<Motion> m = load_motion_for(motion_path, rig);
        if (!m) return report(m.error());
        Result<nlohmann::json> doc = read_json_file(motion_path);  // its bake figures
        auto& mo = out["motion"] = {{"file", motion_path}, {"source", m->source}, {"period_s", m->period},
                                    {"periodic", m->periodic}, {"channels", m->channels.size()},
                                    {"frames", motion_frame_count(m->period, shot->fps, m->periodic)}};
        if (doc && doc->contains("error_px") && m->source == "plant") mo["error_px"] = (*doc)["error_px"];  // (a walk is exact)
        if (doc && doc->contains("info") && (*doc)["info"].contains("max_tip_sway")) mo["max_tip_sway"] = (*doc)["info"]["max_tip_sway"];
        if (const std::string note = motion_loop_note(m.value(), *shot, motion_path); !note.empty()) mo["note"] = note;
    }

    if (as_json) {
        std::cout << out.dump(2) << "\n";
        return 0;
    }
    std::cout << "shot     " << shot->name << " (" << shot->shot_file << ")\n";
    for (const std::string& s : shot->overrides) std::cout << "  set " << s << "\n";
    std::cout << "dynamics " << dynamics_name(shot->dynamics) << "\n"
              << "layers   " << shot->layers_path << "\n";
    if (out.contains("layers")) {
        std::cout << "canvas   " << out["canvas"][0] << " x " << out["canvas"][1] << " px, working space "
                  << out["working_space"].get<std::string>() << "\n";
        for (const auto& l : out["layers"])
            std::cout << "  " << l["name"].get<std::string>() << ": " << l["size"][0] << "x" << l["size"][1] << " at ("
                      << l["origin"][0] << ", " << l["origin"][1] << "), " << count(l["bones"].get<long>(), "bone", "bones")
                      << (l["visible"].get<bool>() ? "" : ", hidden")
                      << (l["blend"] == "normal" ? "" : ", blend " + l["blend"].get<std::string>())
                      << (l.contains("clipped_to") ? ", clipped to '" + l["clipped_to"].get<std::string>() + "'" : "")
                      << (l.contains("moves_with") ? ", moves with it" : "") << "\n";
        for (const auto& g : out["layer_groups"]) {
            std::cout << "  group '" << g["name"].get<std::string>() << "' (" << g["blend"].get<std::string>() << ", "
                      << std::lround(g["opacity"].get<double>() * 100) << " %) composites as one picture:";
            for (const auto& n : g["layers"]) std::cout << " " << n.get<std::string>();
            std::cout << "\n";
        }
        for (const auto& n : out["notes"]) std::cout << "note     " << n.get<std::string>() << "\n";
    }
    std::cout << "rig      " << count(static_cast<long>(rig.nodes.size()), "node", "nodes") << ", "
              << count(static_cast<long>(rig.bones.size()), "bone", "bones") << ", "
              << count(static_cast<long>(rig.roots.size()), "root", "roots") << "\n";
    for (const auto& g : out["groups"]) {
        std::cout << "  group " << g["name"].get<std::string>() << ": " << count(g["bones"].get<long>(), "bone", "bones") << ", f0 " << g["f0_hz"]
                  << " Hz, tau0 " << g["tau0_s"] << " s, A0 " << g["A0"];
        if (g.contains("representative")) {
            const auto& r = g["representative"];
            std::cout << " on its " << std::lround(r["length_px"].get<double>()) << " px branch from bone '"
                      << r["first_bone"].get<std::string>() << "' (" << r["chosen"].get<std::string>() << ")";
        }
        std::cout << "\n";
    }
    if (out.contains("walk")) {
        const auto& w = out["walk"];
        const std::string step = figure(w["step_length_m"].get<double>()) + " m at " + figure(w["speed_m_s"].get<double>()) + " m/s";
        std::cout << "walk     " << figure(w["seconds"].get<double>()) << " s at " << shot->fps << " fps from frame "
                  << shot->start_frame << " (" << w["frames"] << " frames): "
                  << (w["loops"].get<bool>()
                          ? "one gait cycle, two steps of " + step + " walked on the spot, that loops"
                          : count(w["footsteps"].get<long>(), "footstep", "footsteps") + " of " + step +
                                " (its path and speed set its length, not the loop's period)")
                  << "\n";
    } else {
        std::cout << "loop     " << shot->period << " s at " << shot->fps << " fps from frame " << shot->start_frame << " ("
                  << out["loop"]["frames"] << " frames)\n";
    }
    std::cout << "outputs  " << o.directory << "\n";
    for (const char* k : {"plates", "motion", "gltf", "usd"})
        if (!out["outputs"][k].get<std::string>().empty())
            std::cout << "  " << k << ": " << out["outputs"][k].get<std::string>()
                      << (std::string(k) == "motion" ? (out["outputs"]["motion_baked"].get<bool>() ? " (baked)" : " (not baked yet)") : "")
                      << "\n";
    if (o.aces_container)
        std::cout << "  plate format: ACES containers (SMPTE ST 2065-4): ACES2065-1 half RGBA, uncompressed, the composite only\n";
    else std::cout << "  compression: " << o.compression << (dwa ? " at level " + figure(o.dwa_level) : std::string())
                   << (deflates ? ", deflate level " + std::to_string(o.zip_level) : std::string()) << "\n";
    for (const auto& [name, value] : o.metadata) std::cout << "  plate attribute " << name << ": " << value << "\n";
    if (o.cryptomatte > 0 && !o.aces_container)
        std::cout << "  ID mattes: Cryptomatte " << kCryptomatteType << ", " << o.cryptomatte << " ranks a pixel\n";
    if (!o.timecode.empty())
        std::cout << "  time code: " << o.timecode << " at frame " << shot->start_frame << (o.drop_frame ? " (drop-frame)" : "") << "\n";
    if (o.overscan > 0) std::cout << "  overscan: " << o.overscan << " px beyond each canvas edge\n";
    if (o.shutter_angle > 0)
        std::cout << "  motion blur: " << shutter_phrase(o.shutter_angle, o.shutter_offset, o.shutter_samples) << "\n";
    if (out.contains("motion")) {
        const auto& mo = out["motion"];
        auto g3 = [](const nlohmann::ordered_json& v) { return figure(v.get<double>()); };
        std::cout << "motion   " << mo["file"].get<std::string>() << ": " << mo["source"].get<std::string>() << ", "
                  << (mo["periodic"].get<bool>() ? "a loop of " : "") << g3(mo["period_s"]) << " s (" << mo["frames"]
                  << " frames at the shot's rate), " << mo["channels"] << " channels, fits the shot's rig";
        if (mo.contains("error_px")) std::cout << ", within " << g3(mo["error_px"]) << " px of its solution";
        if (mo.contains("max_tip_sway")) std::cout << ", largest tip sway " << g3(mo["max_tip_sway"]) << " of a branch's length";
        std::cout << "\n";
        if (mo.contains("note")) std::cout << "note     " << mo["note"].get<std::string>() << "\n";
    }
    return 0;
}

}  // namespace

void add_inspect_command(CLI::App& app, GlobalOptions& g) {
    auto* cmd = app.add_subcommand("inspect", "print what a shot holds (layers, bones, groups, loop, outputs), or what a plate (*.exr) holds");
    static std::string shot, motion;
    static bool as_json = false, no_layers = false;
    cmd->add_option("shot", shot, "a *.shot.json, or a plate *.exr")->required();
    cmd->add_option("--motion", motion, "also what this motion file is and whether it fits the shot (an error if not)");
    cmd->add_flag("--json", as_json, "print JSON");
    cmd->add_flag("--no-layers", no_layers, "do not read the layer stack (faster)");
    add_set_option(cmd, g);
    cmd->callback([&g] {
        if (lower_extension(shot) != ".exr") {
            exit_status() = inspect(g, shot, motion, as_json, no_layers);
        } else if (!g.set.empty()) {
            exit_status() = report(Error{"", "--set", "changes a shot file's values; a plate has none to change", 2});
        } else if (!motion.empty()) {
            exit_status() = report(Error{"", "--motion", "tells whether a motion file fits a shot; a plate is inspected on its own", 2});
        } else {
            exit_status() = inspect_plate(shot, as_json);
        }
    });
}

}  // namespace dyntex::tool
