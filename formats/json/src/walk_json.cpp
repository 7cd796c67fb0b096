#include "dyntex/formats/walk_json.hpp"

namespace dyntex {

// The object is already validated against schemas/walk.schema.json; what a schema cannot say
// (ordering of profile points) is checked here.
Status parse_walk(const nlohmann::json& j, const std::string& file, WalkParams& out) {
    auto num = [&](const char* key, double& v) { if (j.contains(key)) v = j[key].get<double>(); };
    if (j.contains("path"))
        for (const auto& p : j["path"]) out.path.push_back({p[0].get<double>(), p[1].get<double>()});
    num("speed", out.speed);
    num("horizon_y", out.horizon_y_px);
    num("focal_px", out.focal_px);
    num("view_elevation", out.view_elevation_deg);
    if (j.contains("vanishing_x")) out.vanishing_x_px = j["vanishing_x"].get<double>();
    num("step_length", out.step_length_m);
    num("cadence", out.cadence_hz);
    num("step_width", out.step_width_m);
    num("double_support", out.double_support);
    num("clearance", out.clearance_m);
    num("density", out.density_kg_m3);
    num("thickness", out.thickness_m);
    num("mass", out.body_mass_kg);
    num("max_turn_deg", out.max_turn_deg);
    if (j.contains("cycle")) out.cycle = j["cycle"].get<bool>();
    if (j.contains("profile")) {
        const auto& p = j["profile"];
        const std::string type = p.value("type", "flat");
        out.profile.kind = type == "steps" ? GroundProfile::Kind::Steps
                           : type == "ramp" ? GroundProfile::Kind::Ramp
                                            : GroundProfile::Kind::Flat;
        if (p.contains("points"))
            for (std::size_t i = 0; i < p["points"].size(); ++i) {
                const auto& q = p["points"][i];
                out.profile.points.push_back({q[0].get<double>(), q[1].get<double>()});
                if (i > 0 && out.profile.points[i].x <= out.profile.points[i - 1].x)
                    return Error{file, "/walk/profile/points/" + std::to_string(i),
                                 "profile points must be in increasing distance along the path"};
            }
    }
    return {};
}

}  // namespace dyntex
