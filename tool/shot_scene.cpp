#include "shot_scene.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "dyntex/formats/layer_stack_io.hpp"
#include "dyntex/formats/motion_json.hpp"
#include "dyntex/formats/shot_json.hpp"
#include "dyntex/rig/regions.hpp"
#include "command.hpp"

namespace dyntex::tool {

std::string rig_file(const ShotData& s) { return s.rig_path.empty() ? s.shot_file : s.rig_path; }

std::string shot_motion_path(const ShotData& s) {
    return (std::filesystem::path(s.outputs.directory) / expand_output_name(s.outputs.motion, s)).string();
}

bool shot_motion_baked(const ShotData& s) {
    std::error_code ec;
    return std::filesystem::is_regular_file(shot_motion_path(s), ec);
}

std::string shot_plates_path(const ShotData& s) {
    return (std::filesystem::path(s.outputs.directory) / expand_output_name(s.outputs.plates, s)).string();
}

Result<std::string> motion_to_read(const std::string& given, const ShotData& s, const GlobalOptions& g) {
    if (!given.empty()) return given;
    const std::string own = shot_motion_path(s);
    if (!shot_motion_baked(s))
        return Error{"", "--motion",
                     "no motion file given, and the shot's own (" + own +
                         ") is not there: dyntex bake " + s.shot_file + " writes it (or give --motion X.motion.json, or --rest)",
                     2};
    info(g, "motion: " + own + " (the shot's outputs.motion; --motion names another)");
    return own;
}

Result<std::string> motion_to_read(const std::string& given, const std::string& shot_path, const GlobalOptions& g) {
    if (!given.empty()) {
        if (Status st = check_file_to_read(given); !st) return st.error();
        return given;
    }
    Result<ShotData> shot = load_shot_with_set(g, shot_path);
    if (!shot) return shot.error();
    return motion_to_read(given, *shot, g);
}

void scene_notes(const GlobalOptions& g, const ShotScene& scene) {
    layer_notes(g, scene.shot.layers_path, scene.stack.notes);
    layer_notes(g, rig_file(scene.shot), scene.rig_notes);
}

std::string rig_fit_note(const ShotData& s, const LayerStack& stack, const std::vector<LayerRegionReport>& regions) {
    long paint = 0, along = 0;
    std::vector<std::string> astray;
    for (const LayerRegionReport& r : regions) {
        if (r.bones == 0 || r.opaque_pixels == 0) continue;
        paint += r.opaque_pixels;
        along += r.region_pixels;
        if (r.region_pixels * 4 < r.opaque_pixels) astray.push_back(r.layer);
    }
    if (paint == 0 || along * 4 >= paint) return {};
    std::string names;
    for (std::size_t i = 0; i < astray.size() && i < 3; ++i) names += (i ? ", '" : "'") + astray[i] + "'";
    if (astray.size() > 3) names += " and " + std::to_string(astray.size() - 3) + " more";
    const double W = stack.canvas_width, H = stack.canvas_height;
    long off = 0;
    for (const Node& n : s.rig.nodes) off += !(n.pos.x >= 0 && n.pos.x <= W && n.pos.y >= 0 && n.pos.y <= H);
    return "the rig does not follow the painting: only " + figure(100.0 * static_cast<double>(along) / static_cast<double>(paint), 2) +
           " % of its layers' paint lies along their bones (in their regions; a rig drawn on its painting has most of "
           "it there), so each pixel moves with the nearest bone, not one under it (" +
           (astray.size() == 1 ? "layer " : "layers ") + names + ")" +
           (off > 0 ? "; " + std::to_string(off) + " of its " + count(static_cast<long>(s.rig.nodes.size()), "node", "nodes") +
                          " lie off the " + std::to_string(stack.canvas_width) + "x" + std::to_string(stack.canvas_height) +
                          " canvas"
                    : std::string()) +
           ". Was the painting resized, or its layers moved, after rigging? Fit the rig to it again, or make one with "
           "`dyntex rig --auto`";
}

Status check_rig_fits_layers(const ShotData& s, const LayerStack& stack) {
    const std::string rig_file = tool::rig_file(s);
    const std::vector<int> found = match_layers(s.rig, stack);
    for (std::size_t i = 0; i < found.size(); ++i)
        if (found[i] < 0) {
            // A layer renamed in the painting, or a typo in the rig: name the one meant.
            std::vector<std::string> names;
            for (const Layer& l : stack.layers) names.push_back(l.name);
            const std::string near = closest_match(s.rig.layer_names[i], names);
            std::string msg = "the rig's bones name a layer that " + s.layers_path + " does not have";
            if (!near.empty()) msg += " (did you mean '" + near + "'?)";
            else {
                msg += "; its layers:";
                for (std::size_t k = 0; k < names.size(); ++k) msg += (k ? ", '" : " '") + names[k] + "'";
            }
            return Error{rig_file, "layer '" + s.rig.layer_names[i] + "'", msg};
        }
    // A node may sit off the canvas (a branch entering the frame), but not by more than the
    // canvas's own size: that is a typo or another picture's rig, and its regions would span it.
    const double W = stack.canvas_width, H = stack.canvas_height;
    for (std::size_t n = 0; n < s.rig.nodes.size(); ++n) {
        const glm::dvec2 p = s.rig.nodes[n].pos;
        if (!(p.x >= -W && p.x <= 2 * W && p.y >= -H && p.y <= 2 * H)) {
            const std::string at = "(" + figure(p.x, 6) + ", " + figure(p.y, 6) + ")";
            return Error{rig_file, std::string(s.rig_path.empty() ? "/rig" : "") + "/nodes/" + std::to_string(n) + "/pos",
                         "node '" + s.rig.nodes[n].name + "' at " + at + " is further off the " + std::to_string(stack.canvas_width) +
                             "x" + std::to_string(stack.canvas_height) + " canvas than its own size"};
        }
    }
    return {};
}

Result<Motion> load_motion_for(const std::string& motion_path, const RigData& rig) {
    Result<Motion> m = read_motion(motion_path);
    if (!m) return m.error();
    if (Status fits = motion_fits_rig(m.value(), rig); !fits) {
        Error e = fits.error();
        e.file = motion_path;
        return e;
    }
    return m;
}

std::string motion_loop_note(const Motion& motion, const ShotData& shot, const std::string& motion_path) {
    // A walk's period is its duration (or its gait cycle's), not the shot's loop.
    if (motion.source != "plant" || std::abs(motion.period - shot.period) <= 1e-9 * shot.period) return {};
    return motion_path + ": the motion loops in " + figure(motion.period, 6) + " s, the shot's " + figure(shot.period, 6) +
           " s: it follows the motion; bake again for the shot's loop";
}

Status check_shot_spaces(const ShotData& s, const ColourConfig& cc) {
    for (const auto& [space, pointer] : {std::pair{s.working_space, "/colour/working_space"}, std::pair{s.output_space, "/colour/output_space"}})
        if (!cc.has_space(space))
            return Error{s.shot_file, pointer, "colour space '" + space + "' is not in the OCIO config " + cc.path()};
    return {};
}

Status check_shot_previews(const ShotData& s, const ColourConfig& cc) {
    if (Status st = cc.check_display_view(s.display, s.view, s.output_space, s.look); !st)
        return Error{s.shot_file, st.error().where, st.error().message};
    return {};
}

Result<ShotScene> load_shot_scene(const GlobalOptions& g, const std::string& shot_path, const std::string& ocio_override) {
    Result<ShotData> shot = load_shot_with_set(g, shot_path);
    if (!shot) return shot.error();
    ShotScene scene;
    scene.shot = std::move(shot.value());
    const ShotData& s = scene.shot;

    Result<ColourConfig> cc = ColourConfig::load(!ocio_override.empty() ? ocio_override : s.ocio_config);
    if (!cc) return cc.error();
    scene.colour = cc.value();
    if (Status st = check_shot_spaces(s, scene.colour); !st) return st.error();
    // A role or alias ("scene_linear", "lin_ap1") by the space it names: the plates' headers then
    // name a space, which means the same in another config, where a role may not.
    scene.shot.working_space = scene.colour.space_name(s.working_space);
    scene.shot.output_space = scene.colour.space_name(s.output_space);

    Result<LayerStack> stack = load_layer_stack(s, scene.colour);
    if (!stack) return stack.error();
    scene.stack = std::move(stack.value());

    if (Status st = check_rig_fits_layers(s, scene.stack); !st) return st.error();

    std::vector<LayerRegionReport> regions;
    Result<CardSet> cards = build_cards(s.rig, scene.stack, RegionOptions{}, &regions);
    if (!cards) {
        Error e = cards.error();
        if (e.file.empty()) e.file = s.shot_file;
        return e;
    }
    scene.cards = std::move(cards.value());
    if (std::string note = rig_fit_note(s, scene.stack, regions); !note.empty()) scene.rig_notes.push_back(note);
    return scene;
}

nlohmann::ordered_json layer_groups_json(const LayerStack& stack) {
    auto out = nlohmann::ordered_json::array();
    for (const LayerGroup& g : stack.groups) {
        auto names = nlohmann::ordered_json::array();
        for (int i = g.first; i <= g.last && i < static_cast<int>(stack.layers.size()); ++i)
            names.push_back(stack.layers[static_cast<std::size_t>(i)].name);
        out.push_back({{"name", g.name}, {"opacity", g.opacity},
                       {"blend", group_blend_name(g)}, {"layers", names}});
    }
    return out;
}

}  // namespace dyntex::tool
