// dyntex wind SHOT --points "x,y;..." (--times t,... | --frames f,...|a-b) [--csv]
// Prints the shot's wind (method.md 3.3) at those points and times: m/s, image axes, y down.
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "command.hpp"
#include "dyntex/formats/shot_json.hpp"
#include "dyntex/wind/wind_field.hpp"

namespace dyntex::tool {

namespace {

Error usage(const std::string& option, const std::string& message) { return Error{"", option, message, 2}; }

Result<std::vector<glm::dvec2>> parse_points(const std::string& text) {
    std::vector<glm::dvec2> pts;
    if (has_blank_item(text, ';'))
        return usage("--points", "'" + text + "' has an empty point (two semicolons in a row, or one at an end)");
    for (const auto& item : split(text, ';')) {
        const auto xy = split(item, ',');
        glm::dvec2 p;
        if (xy.size() != 2 || has_blank_item(item, ',') || !parse_number(xy[0], p.x) || !parse_number(xy[1], p.y))
            return usage("--points", "'" + item + "' is not a point 'x,y' (pixels)");
        pts.push_back(p);
    }
    if (pts.empty()) return usage("--points", "give at least one point, e.g. --points \"960,540;100,900\"");
    return pts;
}

}  // namespace

void add_wind_command(CLI::App& app, GlobalOptions& g) {
    struct Args {
        std::string shot, points, times, frames;
        bool csv = false;
    };
    auto args = std::make_shared<Args>();
    auto* cmd = app.add_subcommand("wind", "print the shot's wind velocity (m/s, image axes, y down) at points and times");
    add_set_option(cmd, g);
    cmd->add_option("shot", args->shot, "the *.shot.json")->required();
    cmd->add_option("--points", args->points, "points in pixels: \"x1,y1;x2,y2;...\"")->required();
    auto* times = cmd->add_option("--times", args->times, "times in seconds: t1,t2,...");
    auto* frames = cmd->add_option("--frames", args->frames, "frames f1,f2,..., first-last or first-lastxstep (t = (f - start_frame) / fps)");
    times->excludes(frames);
    cmd->add_flag("--csv", args->csv, "CSV (t,x,y,u,v; with --frames frame,t,x,y,u,v) instead of JSON");
    cmd->callback([args, &g] {
        auto pts = parse_points(args->points);
        if (!pts) return void(exit_status() = report(pts.error()));
        if (args->times.empty() && args->frames.empty())
            return void(exit_status() = report(usage("", "give --times or --frames")));
        auto shot = load_shot_with_set(g, args->shot);
        if (!shot) return void(exit_status() = report(shot.error()));
        // Only a plant shot's bake feels the wind: for a walk or a rest shot this is the field
        // its "wind" (or the default) describes, which moves nothing.
        if (shot->dynamics != Dynamics::Plant)
            info(g, std::string("note: ") + shot->shot_file + ": this shot's dynamics is " +
                        (shot->dynamics == Dynamics::Walk ? "a walk" : "rest") + ": no wind moves it; this is the field its /wind describes");
        // With --frames, each row also says its frame: t = (f - start_frame) / fps.
        std::vector<long> frame_numbers;
        Result<std::vector<double>> ts = std::vector<double>{};
        if (args->times.empty()) {
            Result<std::vector<long>> f = parse_frame_list(args->frames, "--frames", 10000000);
            if (!f) return void(exit_status() = report(f.error()));
            frame_numbers = std::move(f.value());
            for (long n : frame_numbers) ts->push_back(static_cast<double>(n - shot->start_frame) / shot->fps);
        } else {
            ts = parse_times(args->times, "--times");
        }
        if (!ts) return void(exit_status() = report(ts.error()));
        auto wind = WindField::make(shot->wind, shot->period, shot->pixels_per_metre);
        if (!wind) {
            Error e = wind.error();
            e.file = shot->shot_file.empty() ? args->shot : shot->shot_file;
            return void(exit_status() = report(e));
        }
        if (args->csv) {
            std::printf(frame_numbers.empty() ? "t,x,y,u,v\n" : "frame,t,x,y,u,v\n");
            for (std::size_t k = 0; k < ts->size(); ++k)
                for (const auto& p : *pts) {
                    const double t = (*ts)[k];
                    const glm::dvec2 u = wind->velocity(p, t);
                    if (!frame_numbers.empty()) std::printf("%ld,", frame_numbers[k]);
                    std::printf("%.17g,%.17g,%.17g,%.17g,%.17g\n", t, p.x, p.y, u.x, u.y);
                }
            return;
        }
        nlohmann::ordered_json j;  // keys in the documented order
        if (!frame_numbers.empty()) j["frames"] = frame_numbers;
        j["times"] = *ts;
        j["points"] = nlohmann::ordered_json::array();
        for (const auto& p : *pts) j["points"].push_back({p.x, p.y});
        j["velocity"] = nlohmann::ordered_json::array();
        for (double t : *ts) {
            nlohmann::ordered_json row = nlohmann::ordered_json::array();
            for (const auto& p : *pts) {
                const glm::dvec2 u = wind->velocity(p, t);
                row.push_back({u.x, u.y});
            }
            j["velocity"].push_back(std::move(row));
        }
        std::cout << j.dump() << "\n";
    });
}

}  // namespace dyntex::tool
