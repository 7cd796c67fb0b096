#include "dyntex/formats/motion_json.hpp"

#include "dyntex/formats/atomic_file.hpp"
#include "dyntex/formats/shot_json.hpp"

namespace dyntex {

namespace {

using ojson = nlohmann::ordered_json;

const char* kind_name(ChannelKind k) {
    switch (k) {
        case ChannelKind::BoneAngle: return "bone_angle";
        case ChannelKind::RootX: return "root_x";
        case ChannelKind::RootY: return "root_y";
        case ChannelKind::RootScale: return "root_scale";
        case ChannelKind::RootMirror: return "root_mirror";
        case ChannelKind::BoneLocalAngle: return "bone_local_angle";
    }
    return "bone_angle";
}

// nlohmann::json (std::map) -> ordered_json with keys sorted: deterministic.
ojson ordered(const nlohmann::json& j) { return ojson::parse(j.dump()); }

}  // namespace

std::string motion_to_string(const Motion& m, const RigData& rig, const nlohmann::json& extra_info) {
    ojson doc;
    doc["schema"] = "dyntex.motion";
    doc["version"] = 1;
    doc["source"] = m.source;
    doc["period"] = m.period;
    doc["fps"] = m.fps;
    doc["periodic"] = m.periodic;
    if (extra_info.is_object() && extra_info.contains("error_px")) doc["error_px"] = extra_info["error_px"];
    if (extra_info.is_object() && extra_info.contains("compression_ratio"))
        doc["compression_ratio"] = extra_info["compression_ratio"];
    doc["node_count"] = rig.nodes.size();
    ojson bones = ojson::array();
    for (const Bone& b : rig.bones) bones.push_back(ojson::array({b.from, b.to}));
    doc["bones"] = bones;
    ojson channels = ojson::array();
    for (const Channel& c : m.channels) {
        ojson ch;
        ch["kind"] = kind_name(c.kind);
        ch["index"] = c.index;
        if (c.kind == ChannelKind::BoneLocalAngle) ch["parent"] = c.parent;
        const bool bone = c.kind == ChannelKind::BoneAngle || c.kind == ChannelKind::BoneLocalAngle;
        if (bone && c.index >= 0 && c.index < static_cast<int>(rig.bones.size()))
            ch["name"] = rig.bones[c.index].name;
        if (c.is_sampled()) {
            ch["t0"] = c.t0;
            ch["dt"] = c.dt;
            ch["samples"] = c.samples;
        } else {
            ch["mean"] = c.mean;
            ojson h = ojson::array();
            for (const auto& v : c.harmonics) h.push_back(ojson::array({v.real(), v.imag()}));
            ch["harmonics"] = h;
        }
        channels.push_back(ch);
    }
    doc["channels"] = channels;
    doc["info"] = extra_info.is_object() ? ordered(extra_info) : ojson::object();
    return doc.dump() + "\n";
}

Status write_motion(const std::string& path, const Motion& m, const RigData& rig, const nlohmann::json& extra_info) {
    return write_file_atomic(path, motion_to_string(m, rig, extra_info));
}

Result<Motion> read_motion(const std::string& path) {
    Result<nlohmann::json> doc = read_json_file(path);
    if (!doc) return doc.error();
    const nlohmann::json& j = doc.value();
    if (Status s = validate_against_schema(j, "motion", path); !s) return s.error();
    Motion m;
    m.source = j.at("source").get<std::string>();
    m.period = j.at("period").get<double>();
    m.fps = j.at("fps").get<double>();
    m.periodic = j.at("periodic").get<bool>();
    const auto& chs = j.at("channels");
    for (std::size_t i = 0; i < chs.size(); ++i) {
        const auto& cj = chs[i];
        Channel c;
        const std::string kind = cj.at("kind").get<std::string>();
        c.kind = kind == "root_x" ? ChannelKind::RootX : kind == "root_y" ? ChannelKind::RootY
               : kind == "root_scale" ? ChannelKind::RootScale : kind == "root_mirror" ? ChannelKind::RootMirror
               : kind == "bone_local_angle" ? ChannelKind::BoneLocalAngle : ChannelKind::BoneAngle;
        c.index = cj.at("index").get<int>();
        if (c.kind == ChannelKind::BoneLocalAngle) {
            const std::string where = "/channels/" + std::to_string(i) + "/parent";
            if (!cj.contains("parent")) return Error{path, where, "a bone_local_angle channel needs its parent bone"};
            c.parent = cj.at("parent").get<int>();
            if (c.parent == c.index) return Error{path, where, "a bone cannot be its own parent"};
            if (j.contains("bones") && (static_cast<std::size_t>(c.parent) >= j["bones"].size() ||
                                        static_cast<std::size_t>(c.index) >= j["bones"].size()))
                return Error{path, "/channels/" + std::to_string(i), "index or parent is not one of the file's bones"};
        }
        if (cj.contains("samples")) {
            c.t0 = cj.value("t0", 0.0);
            c.dt = cj.at("dt").get<double>();
            c.samples = cj.at("samples").get<std::vector<double>>();
            if (c.samples.empty())
                return Error{path, "/channels/" + std::to_string(i) + "/samples", "a sampled channel needs samples"};
        } else {
            c.mean = cj.value("mean", 0.0);
            for (const auto& h : cj.value("harmonics", nlohmann::json::array()))
                c.harmonics.emplace_back(h[0].get<double>(), h[1].get<double>());
        }
        m.channels.push_back(std::move(c));
    }
    return m;
}

}  // namespace dyntex
