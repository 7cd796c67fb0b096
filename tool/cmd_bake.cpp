// dyntex bake SHOT -o X.motion.json [--solver spectral|superposition] [--no-base-inertia] [--error-px E]
// Bakes the shot's dynamics into a motion file: plants (method.md 3) as Fourier series, walks
// (method.md 4) as sampled channels.
#include <filesystem>
#include <nlohmann/json.hpp>

#include "command.hpp"
#include "dyntex/formats/colour.hpp"
#include "dyntex/formats/layer_stack_io.hpp"
#include "dyntex/formats/motion_json.hpp"
#include "dyntex/formats/shot_json.hpp"
#include "dyntex/plant/plant.hpp"
#include "dyntex/rig/regions.hpp"
#include "dyntex/walk/walk.hpp"
#include "shot_scene.hpp"
#include "stages.hpp"

namespace dyntex::tool {

namespace {

/// The shot's rig, with bone widths measured from its layers when a group asks for thickness
/// from the image (method.md 3.2); otherwise the rig as is (the layers are not read).
Result<RigData> rig_with_widths(const ShotData& s, const GlobalOptions& g) {
    RigData rig = s.rig;
    bool wanted = false;
    for (const PlantGroup& pg : rig.groups) wanted = wanted || pg.thickness_from_image;
    if (!wanted || !rig.bone_width_px.empty()) return rig;
    Result<ColourConfig> cc = ColourConfig::load(s.ocio_config);
    if (!cc) return cc.error();
    Result<LayerStack> stack = load_layer_stack(s, *cc);
    if (!stack) return stack.error();
    rig.bone_width_px = measure_bone_widths(rig, *stack);
    info(g, "bake: thickness from the image: measured " + std::to_string(rig.bone_width_px.size()) + " bone widths");
    return rig;
}

/// "0.0367 px", "1e-12 px": three significant digits, whatever the size.
std::string px(double v) { return figure(v) + " px"; }

/// A note per group whose branches sway beyond the linear beam's range (they fold instead of
/// bending), and the same in the motion file's info ("over_sway").
void sway_notes(const GlobalOptions& g, const RigData& rig, const std::vector<OverSway>& over, nlohmann::json& facts) {
    auto& list = facts["over_sway"] = nlohmann::json::array();
    for (const OverSway& o : over) {
        const std::string group = rig.groups[static_cast<std::size_t>(o.group)].name;
        const std::string bone = rig.bones[static_cast<std::size_t>(o.first_bone)].name;
        list.push_back({{"group", group}, {"branches", o.branches}, {"of", o.group_branches}, {"worst_first_bone", bone},
                        {"worst_length_px", o.length_px}, {"worst_tip_sway", o.peak}});
        info(g, "note: group '" + group + "': " + std::to_string(o.branches) + " of its " + std::to_string(o.group_branches) +
                    " branches sway beyond the linear beam's range (tip deflection up to " + figure(o.peak) +
                    " of the branch's length, the model holds to " + figure(kLinearSwayLimit) + "; worst: the " +
                    std::to_string(std::lround(o.length_px)) + " px branch from bone '" + bone +
                    "'), so they fold instead of bending: lower the group's A0, or make a longer branch its "
                    "representative (A0 is that branch's sway; shorter ones sway less)");
    }
}

Result<BakeOutcome> bake_plant_stage(const ShotData& s, const BakeRequest& a, const GlobalOptions& g) {
    PlantOptions opt;
    opt.solver = s.solver;
    if (a.solver == "superposition") opt.solver = PeriodicSolver::Superposition;
    if (a.solver == "spectral") opt.solver = PeriodicSolver::Spectral;
    opt.base_inertia = s.base_inertia && !a.no_base_inertia;
    opt.error_px = a.error_px > 0 ? a.error_px : s.error_px;
    opt.threads = g.threads;
    PlantReport rep;
    Result<RigData> rig = rig_with_widths(s, g);
    if (!rig) {
        Error e = rig.error();
        if (e.file.empty()) e.file = s.shot_file;
        return e;
    }
    Result<Motion> m = bake_plant(*rig, s.wind, s.period, s.fps, s.pixels_per_metre, opt, &rep);
    if (!m) {
        Error e = m.error();
        if (e.file.empty()) e.file = s.shot_file;
        return e;
    }
    BakeOutcome out{std::move(m.value()), {{"shot", s.name}}};
    auto& facts = out.facts;
    facts["error_px"] = rep.max_error_px;
    // The file's own "compression_ratio" (bytes, set by write_motion) is the one users read; this
    // is the baker's count of stored numbers against per-frame node coordinates.
    facts["compression_ratio_numbers"] = rep.compression_ratio;
    facts["solver"] = opt.solver == PeriodicSolver::Spectral ? "spectral" : "superposition";
    facts["base_inertia"] = opt.base_inertia;
    facts["error_bound_px"] = opt.error_px;
    facts["branches"] = rep.branches;
    facts["time_samples"] = rep.time_samples;
    facts["harmonics_kept"] = rep.harmonics_kept;
    if (g.stats)
        info(g, "bake: " + count(rep.bones, "bone", "bones") + ", " + count(rep.branches, "branch", "branches") + ", " +
                    figure(rep.seconds) + " s (wind " + figure(rep.wind_seconds) + " s)");
    info(g, "bake: max error " + px(rep.max_error_px) + " (bound " + px(opt.error_px) + ")");
    facts["max_tip_sway"] = rep.max_tip_sway;
    if (g.stats && rep.max_tip_sway_group >= 0) {
        char line[160];
        std::snprintf(line, sizeof line, "bake: largest tip sway %.3f of a branch's length (the linear range: %.2f), group '",
                      rep.max_tip_sway, kLinearSwayLimit);
        info(g, line + rig->groups[static_cast<std::size_t>(rep.max_tip_sway_group)].name + "'");
    }
    // The compression keeps every harmonic below the sampling limit before it gives up: what is
    // left is the loop's own content at that limit (or float rounding of a bound below it).
    if (!(rep.max_error_px <= opt.error_px))
        info(g, "note: the baked motion misses its error bound (" + px(rep.max_error_px) + " > " + px(opt.error_px) +
                    ") with every harmonic kept: the loop moves faster than its " +
                    std::to_string(rep.time_samples) + " samples a period resolve" +
                    (rep.over_sway.empty() ? std::string(" (or the bound is below float precision)") : ", as branches that fold do"));
    sway_notes(g, *rig, rep.over_sway, facts);
    return out;
}

nlohmann::json vec(glm::dvec3 v) { return {v.x, v.y, v.z}; }

Result<BakeOutcome> bake_walk_stage(const ShotData& s, const GlobalOptions& g) {
    WalkReport rep;
    Result<Motion> m = simulate_walk(s.rig, s.walk, s.pixels_per_metre, s.fps, &rep);
    if (!m) {
        Error e = m.error();
        if (e.file.empty()) e.file = s.shot_file;
        return e;
    }
    BakeOutcome out{std::move(m.value()), {{"shot", s.name}}};
    auto& facts = out.facts;
    facts["error_px"] = 0.0;  // sampled channels: exact at the samples
    facts["body_mass_kg"] = rep.body_mass_kg;
    facts["body_height_m"] = rep.body_height_m;
    facts["step_length_m"] = rep.step_length_m;
    facts["cadence_hz"] = rep.cadence_hz;
    facts["max_iterations"] = rep.max_iterations;
    facts["max_com_error_m"] = rep.max_com_error_m;
    // Footstep events and GRF samples, so the walk can be inspected (issue 8, "Output").
    auto& steps = facts["footsteps"] = nlohmann::json::array();
    for (const Footstep& f : rep.footsteps)
        steps.push_back({{"foot", f.foot == 0 ? "left" : "right"}, {"t_land", f.t_land}, {"t_off", f.t_off},
                         {"image_px", {f.image_px.x, f.image_px.y}}, {"world_m", vec(f.world_m)},
                         {"heading_rad", f.heading_rad}, {"path_heading_rad", f.path_heading_rad},
                         {"com_m", vec(f.com_m)}, {"iterations", f.iterations}, {"com_error_m", f.com_error_m}});
    auto& grf = facts["grf"] = nlohmann::json::array();
    for (const GrfSample& gs : rep.grf)
        grf.push_back({{"t", gs.t}, {"left_n", vec(gs.left_n)}, {"right_n", vec(gs.right_n)}, {"com_m", vec(gs.com_m)}});
    info(g, "bake: walk of " + figure(rep.seconds) + " s, " +
                count(static_cast<long>(rep.footsteps.size()), "footstep", "footsteps") + ", worst COM miss " +
                figure(rep.max_com_error_m * 1000) + " mm in at most " + count(rep.max_iterations, "iteration", "iterations"));
    return out;
}

struct BakeArgs {
    std::string shot, out;
    BakeRequest request;
};

int run_bake(const BakeArgs& a, const GlobalOptions& g) {
    Result<ShotData> shot = load_shot_with_set(g, a.shot);
    if (!shot) return report(shot.error());
    const ShotData& s = shot.value();
    // The modal solver's options would do nothing for a walk or a rest shot, so say so.
    if (s.dynamics != Dynamics::Plant) {
        const char* option = !a.request.solver.empty()   ? "--solver"
                             : a.request.no_base_inertia ? "--no-base-inertia"
                             : a.request.error_px > 0    ? "--error-px"
                                                         : nullptr;
        if (option)
            return report(Error{"", option,
                                std::string("applies to a plant's bake (modal beams); this shot's dynamics is ") +
                                    (s.dynamics == Dynamics::Walk ? "a walk" : "rest"),
                                2});
    }
    std::string out = a.out;
    if (out.empty()) out = shot_motion_path(s);
    Result<BakeOutcome> baked = bake_stage(s, a.request, g);
    if (!baked) return report(baked.error());
    if (Status st = write_motion(out, baked->motion, s.rig, baked->facts); !st) return report(st.error());
    std::string ratio;
    if (auto doc = read_json_file(out); doc && doc->contains("compression_ratio") && (*doc)["compression_ratio"].is_number())
        ratio = ", " + figure((*doc)["compression_ratio"].get<double>()) + "x smaller than per-frame node positions";
    info(g, "wrote " + out + ratio);
    return 0;
}

}  // namespace

Result<BakeOutcome> bake_stage(const ShotData& s, const BakeRequest& request, const GlobalOptions& g) {
    if (s.dynamics != Dynamics::Rest) {
        Result<BakeOutcome> r = s.dynamics == Dynamics::Plant ? bake_plant_stage(s, request, g) : bake_walk_stage(s, g);
        // A solve pushed out of any physical range (a scale or wind off by many orders) overflows;
        // say so rather than write a motion of NaNs that no reader takes.
        if (r) {
            if (const int c = first_non_finite_channel(r->motion); c >= 0) {
                const Channel& ch = r->motion.channels[static_cast<std::size_t>(c)];
                const bool bone = ch.kind == ChannelKind::BoneAngle || ch.kind == ChannelKind::BoneLocalAngle;
                std::string what = "channel " + std::to_string(c);
                if (bone && ch.index >= 0 && static_cast<std::size_t>(ch.index) < s.rig.bones.size()) {
                    const Bone& b = s.rig.bones[static_cast<std::size_t>(ch.index)];
                    what = "bone '" + b.name + "'";
                    if (b.group >= 0 && static_cast<std::size_t>(b.group) < s.rig.groups.size())
                        what += " (group '" + s.rig.groups[static_cast<std::size_t>(b.group)].name + "')";
                }
                return Error{s.shot_file, s.dynamics == Dynamics::Plant ? "/wind" : "/walk",
                             "the simulation of " + what + " gave values that are not finite numbers: the shot's " +
                                 (s.dynamics == Dynamics::Plant
                                      ? "scale (/scale/pixels_per_metre), wind or the rig's groups are"
                                      : "scale (/scale/pixels_per_metre) or walk is") +
                                 " far outside any physical range"};
            }
        }
        // What the command line changed in the shot for this bake, for whoever reads the motion.
        if (r && !s.overrides.empty()) r->facts["set"] = s.overrides;
        return r;
    }
    BakeOutcome out;
    out.motion.source = "rest";
    out.motion.period = s.period;
    out.motion.fps = s.fps;
    out.facts = {{"shot", s.name}, {"error_px", 0.0}};
    if (!s.overrides.empty()) out.facts["set"] = s.overrides;
    return out;
}

void add_bake_command(CLI::App& app, GlobalOptions& g) {
    auto* cmd = app.add_subcommand("bake", "bake the shot's dynamics into a looping motion file (*.motion.json)");
    add_set_option(cmd, g);
    auto a = std::make_shared<BakeArgs>();
    cmd->add_option("shot", a->shot, "the shot file (*.shot.json)")->required();
    cmd->add_option("-o,--output", a->out, "motion file to write (default: the shot's outputs.motion)");
    cmd->add_option("--solver", a->request.solver, "periodic steady state: spectral (exact, default) or superposition (paper eq. 5)")
        ->check(CLI::IsMember({"spectral", "superposition"}));
    cmd->add_flag("--no-base-inertia", a->request.no_base_inertia, "leave out the parent's base acceleration on child branches");
    cmd->add_option("--error-px", a->request.error_px, "px: Fourier compression bound (default: the shot's, 0.05)")
        ->check(number_in(0, 1000, true));
    cmd->callback([a, &g] { exit_status() = run_bake(*a, g); });
}

}  // namespace dyntex::tool
