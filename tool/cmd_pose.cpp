// dyntex pose SHOT --motion X.motion.json --times t1,t2,... [--rest]
// Prints node positions (px, image axes, the rig's node order) at those times as JSON.
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "command.hpp"
#include "dyntex/core/pose.hpp"
#include "dyntex/formats/shot_json.hpp"
#include "shot_scene.hpp"

namespace dyntex::tool {

namespace {

struct PoseArgs {
    std::string shot, motion, times;
    bool rest = false;
};

int run_pose(const PoseArgs& a, const GlobalOptions& g) {
    std::vector<double> times{0.0};
    if (!a.times.empty()) {
        Result<std::vector<double>> ts = parse_times(a.times, "--times");
        if (!ts) return report(ts.error());
        times = std::move(ts.value());
    }
    Result<ShotData> shot = load_shot_with_set(g, a.shot);
    if (!shot) return report(shot.error());
    const RigData& rig = shot->rig;
    Motion motion;
    if (!a.rest) {
        Result<std::string> path = motion_to_read(a.motion, *shot, g);
        if (!path) return report(path.error());
        Result<Motion> m = load_motion_for(*path, rig);
        if (!m) return report(m.error());
        motion = std::move(m.value());
    }
    nlohmann::json out;
    out["times"] = times;
    nlohmann::json bones = nlohmann::json::array();
    for (const Bone& b : rig.bones) bones.push_back({b.from, b.to});
    out["bones"] = bones;
    nlohmann::json positions = nlohmann::json::array();
    for (double t : times) {
        const Pose p = a.rest ? Pose::rest(rig) : motion.evaluate(t, rig.bones.size(), rig.nodes.size());
        nlohmann::json at = nlohmann::json::array();
        for (const glm::dvec2& q : node_positions(rig, p)) at.push_back({q.x, q.y});
        positions.push_back(at);
    }
    out["positions"] = positions;
    std::cout << out.dump() << "\n";
    return 0;
}

}  // namespace

void add_pose_command(CLI::App& app, GlobalOptions& g) {
    auto* cmd = app.add_subcommand("pose", "print the rig's node positions (px) at given times of a motion file, as JSON");
    add_set_option(cmd, g);
    auto a = std::make_shared<PoseArgs>();
    cmd->add_option("shot", a->shot, "the shot file (*.shot.json)")->required();
    auto* motion_opt = cmd->add_option("--motion", a->motion,
                                       "motion file (*.motion.json) from dyntex bake (default: the shot's outputs.motion, where bake writes it)");
    cmd->add_option("--times", a->times, "comma-separated times in seconds, e.g. 0,0.5,10");
    cmd->add_flag("--rest", a->rest, "the rest pose instead of the motion")->excludes(motion_opt);
    cmd->callback([a, &g] { exit_status() = run_pose(*a, g); });
}

}  // namespace dyntex::tool
