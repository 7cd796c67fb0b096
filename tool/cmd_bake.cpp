// dyntex bake SHOT -o X.motion.json [--solver spectral|superposition] [--no-base-inertia] [--error-px E]
// Bakes the shot's dynamics into a motion file (method.md 3: plants).
#include <filesystem>
#include <nlohmann/json.hpp>

#include "command.hpp"
#include "dyntex/formats/motion_json.hpp"
#include "dyntex/formats/shot_json.hpp"
#include "dyntex/plant/plant.hpp"

namespace dyntex::tool {

namespace {

struct BakeArgs {
    std::string shot, out, solver;
    bool no_base_inertia = false;
    double error_px = -1;
};

int run_bake(const BakeArgs& a, const GlobalOptions& g) {
    Result<ShotData> shot = load_shot(a.shot);
    if (!shot) return report(shot.error());
    const ShotData& s = shot.value();
    std::string out = a.out;
    if (out.empty()) out = (std::filesystem::path(s.outputs.directory) / expand_output_name(s.outputs.motion, s)).string();

    if (s.dynamics == Dynamics::Walk)
        return report(Error{a.shot, "/dynamics", "walk dynamics are baked by the walk room (not hooked into 'dyntex bake' yet)"});
    Motion motion;
    nlohmann::json facts = {{"shot", s.name}};
    if (s.dynamics == Dynamics::Rest) {
        motion.source = "rest";
        motion.period = s.period;
        motion.fps = s.fps;
        facts["error_px"] = 0.0;
        facts["compression_ratio"] = 0.0;
    } else {
        PlantOptions opt;
        opt.solver = s.solver;
        if (a.solver == "superposition") opt.solver = PeriodicSolver::Superposition;
        if (a.solver == "spectral") opt.solver = PeriodicSolver::Spectral;
        opt.base_inertia = s.base_inertia && !a.no_base_inertia;
        opt.error_px = a.error_px > 0 ? a.error_px : s.error_px;
        opt.threads = g.threads;
        PlantReport rep;
        Result<Motion> m = bake_plant(s.rig, s.wind, s.period, s.fps, s.pixels_per_metre, opt, &rep);
        if (!m) {
            Error e = m.error();
            if (e.file.empty()) e.file = a.shot;
            return report(e);
        }
        motion = std::move(m.value());
        facts["error_px"] = rep.max_error_px;
        facts["compression_ratio"] = rep.compression_ratio;
        facts["solver"] = opt.solver == PeriodicSolver::Spectral ? "spectral" : "superposition";
        facts["base_inertia"] = opt.base_inertia;
        facts["error_bound_px"] = opt.error_px;
        facts["branches"] = rep.branches;
        facts["time_samples"] = rep.time_samples;
        facts["harmonics_kept"] = rep.harmonics_kept;
        if (g.stats)
            info(g, "bake: " + std::to_string(rep.bones) + " bones, " + std::to_string(rep.branches) + " branches, " +
                        std::to_string(rep.seconds) + " s (wind " + std::to_string(rep.wind_seconds) + " s)");
        info(g, "bake: max error " + std::to_string(rep.max_error_px) + " px, compression " +
                    std::to_string(rep.compression_ratio) + "x");
    }
    if (Status st = write_motion(out, motion, s.rig, facts); !st) return report(st.error());
    info(g, "wrote " + out);
    return 0;
}

}  // namespace

void add_bake_command(CLI::App& app, GlobalOptions& g) {
    auto* cmd = app.add_subcommand("bake", "bake the shot's dynamics into a looping motion file (*.motion.json)");
    auto a = std::make_shared<BakeArgs>();
    cmd->add_option("shot", a->shot, "the shot file (*.shot.json)")->required();
    cmd->add_option("-o,--output", a->out, "motion file to write (default: the shot's outputs.motion)");
    cmd->add_option("--solver", a->solver, "periodic steady state: spectral (exact, default) or superposition (paper eq. 5)")
        ->check(CLI::IsMember({"spectral", "superposition"}));
    cmd->add_flag("--no-base-inertia", a->no_base_inertia, "leave out the parent's base acceleration on child branches");
    cmd->add_option("--error-px", a->error_px, "px: Fourier compression bound (default: the shot's, 0.05)")
        ->check(CLI::PositiveNumber);
    cmd->callback([a, &g] { exit_status() = run_bake(*a, g); });
}

}  // namespace dyntex::tool
