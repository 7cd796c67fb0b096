#include "dyntex/formats/walk_json.hpp"

namespace dyntex {

Status parse_walk(const nlohmann::json& j, const std::string& file, WalkParams& out) {
    (void)file;
    if (j.contains("path"))
        for (const auto& p : j["path"]) out.path.push_back({p[0].get<double>(), p[1].get<double>()});
    if (j.contains("speed")) out.speed = j["speed"].get<double>();
    if (j.contains("horizon_y")) out.horizon_y_px = j["horizon_y"].get<double>();
    return {};
}

}  // namespace dyntex
