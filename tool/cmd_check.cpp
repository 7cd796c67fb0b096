// dyntex check PLATES: is a plate sequence complete, readable, of one render and one layout?
// For a delivery or a farm's output, before it goes to comp: no shot is needed. Given a shot
// instead, its own plates (outputs.plates) and, by default, the frames of its loop.
//   dyntex check plates/bamboo.####.exr [--frames 1001-1240] [--headers-only] [--json]
//   dyntex check bamboo.shot.json
#include <iostream>
#include <limits>

#include <nlohmann/json.hpp>

#include "command.hpp"
#include "dyntex/formats/atomic_file.hpp"
#include "dyntex/formats/motion_json.hpp"
#include "dyntex/formats/plate_sequence.hpp"
#include "dyntex/render/renderer.hpp"
#include "shot_scene.hpp"

namespace dyntex::tool {

namespace {

struct CheckArgs {
    std::string pattern, frames;
    bool headers_only = false, as_json = false;
};

// A shot's plates: its outputs.plates pattern, and (unless --frames says) the frames of one
// loop from its start frame, as render makes by default: the loop of the shot's own motion file
// when there is one (a walk's length is its motion's), else loop.period for a plant or rest shot.
Status shot_plates(const CheckArgs& a, const GlobalOptions& g, std::string& pattern, std::optional<std::vector<int>>& frames) {
    Result<ShotData> shot = load_shot_with_set(g, a.pattern);
    if (!shot) return shot.error();
    pattern = shot_plates_path(*shot);
    if (frames) return {};
    double period = shot->period;
    bool periodic = true;
    std::string from = "loop.period";
    const std::string own = shot_motion_path(*shot);
    if (shot_motion_baked(*shot)) {
        Result<Motion> m = read_motion(own);
        if (!m) return m.error();
        period = m->period;
        periodic = m->periodic;
        from = own;
    } else if (shot->dynamics == Dynamics::Walk) {
        info(g, "note: no motion file at " + own + " tells how long the walk is: the frames on disk are checked");
        return {};
    }
    const long n = motion_frame_count(period, shot->fps, periodic);
    frames.emplace();
    for (long i = 0; i < n; ++i) frames->push_back(shot->start_frame + static_cast<int>(i));
    info(g, "checking " + pattern + (periodic ? ", one loop of " : ", the walk's ") + count(n, "frame", "frames") + " from " + std::to_string(shot->start_frame) +
                " (" + from + ")");
    return {};
}

int run_check(const CheckArgs& a, const GlobalOptions& g) {
    std::optional<std::vector<int>> frames;
    if (!a.frames.empty()) {
        Result<std::vector<long>> list = parse_frame_list(a.frames, "--frames", 1'000'000);
        if (!list) return report(list.error());
        frames.emplace(list->begin(), list->end());
    }
    std::string pattern = a.pattern;
    if (lower_extension(a.pattern) == ".json") {  // a shot (another kind of JSON says what it is)
        if (Status st = shot_plates(a, g, pattern, frames); !st) return report(st.error());
    } else if (!g.set.empty()) {
        return report(Error{"", "--set " + g.set.front(), "changes a shot: a plate pattern is checked without one", 2});
    }
    std::size_t start = 0, end = 0;
    if (!find_frame_token(pattern, start, end))
        return report(Error{"", "plates", "'" + pattern + "' has no frame token (#### or %04d): give the sequence's pattern", 2});
    // -j as render resolves it; check_plate_sequence() takes no more threads than plates.
    const int threads = render::worker_count(g.threads, std::numeric_limits<long>::max());
    const PlateSequenceReport r = check_plate_sequence(pattern, frames, !a.headers_only, threads);
    if (r.frames.empty()) return report(Error{r.pattern, "", "no plates match this pattern"});

    if (a.as_json) {
        nlohmann::ordered_json out;
        out["pattern"] = r.pattern;
        out["frames"] = frame_list_text(r.frames);
        out["checked"] = r.frames.size();
        out["present"] = r.present;
        out["pixels_decoded"] = !a.headers_only;
        if (r.reference) {
            const PlateInfo& p = *r.reference;
            out["reference"] = {{"frame", r.reference_frame},
                                {"width", p.display_window[2] - p.display_window[0] + 1},
                                {"height", p.display_window[3] - p.display_window[1] + 1},
                                {"parts", p.parts.size()},
                                {"compression", p.compression},
                                {"colour_space", p.colour_space},
                                {"fps", p.fps},
                                {"render_key", p.render_key}};
        }
        out["problems"] = nlohmann::ordered_json::array();
        for (const auto& pr : r.problems) out["problems"].push_back({{"frame", pr.frame}, {"path", pr.path}, {"problem", pr.what}});
        std::cout << out.dump(2) << "\n";
    } else {
        std::cout << r.pattern << ": " << count(static_cast<long>(r.frames.size()), "frame", "frames") << " ("
                  << frame_list_text(r.frames) << "), " << r.present << " present\n";
        if (r.reference) {
            const PlateInfo& p = *r.reference;
            std::cout << "  as frame " << r.reference_frame << ": " << p.display_window[2] - p.display_window[0] + 1 << " x "
                      << p.display_window[3] - p.display_window[1] + 1 << ", " << count(static_cast<long>(p.parts.size()), "part", "parts")
                      << ", " << p.compression << ", " << (p.colour_space.empty() ? std::string("no colour space") : p.colour_space)
                      << ", " << (p.fps > 0 ? figure(p.fps) + " fps" : std::string("no frame rate"))
                      << (p.render_key.empty() ? "" : ", render key " + p.render_key) << "\n";
        }
        for (const auto& pr : r.problems) std::cout << "  frame " << pr.frame << ": " << pr.what << "\n";
        if (r.problems.empty())
            info(g, "all " + count(static_cast<long>(r.frames.size()), "plate", "plates") +
                        (a.headers_only ? " present, with readable headers" : " present, complete and readable") +
                        ", of one render and one layout");
        else
            std::cerr << "dyntex: " << r.pattern << ": " << count(static_cast<long>(r.problems.size()), "problem", "problems")
                      << " in " << count(static_cast<long>(r.frames.size()), "frame", "frames") << "\n";
    }
    return r.problems.empty() ? 0 : 1;
}

}  // namespace

void add_check_command(CLI::App& app, GlobalOptions& g) {
    auto* cmd = app.add_subcommand(
        "check", "check a plate sequence: every frame present, complete and readable, of one render and one layout");
    auto a = std::make_shared<CheckArgs>();
    cmd->add_option("plates", a->pattern,
                    "the sequence's pattern, e.g. out/bamboo/plates/bamboo.####.exr, or a shot (*.shot.json): its outputs.plates, "
                    "one loop (or a walk's frames) by default")
        ->required();
    cmd->add_option("--frames", a->frames,
                    "the frames it must hold: 1001-1240, 1001-1240x2 or 1001,1005 (default: the first to the last on disk)");
    cmd->add_flag("--headers-only", a->headers_only, "read the headers and chunk tables only, not every pixel (faster, but a truncated or damaged chunk can pass)");
    cmd->add_flag("--json", a->as_json, "print JSON");
    add_set_option(cmd, g);
    cmd->callback([a, &g] { exit_status() = run_check(*a, g); });
}

}  // namespace dyntex::tool
