// Writes one example: <name>.psd, layers/*.png + manifest.json, <name>.rig.json, the two shot
// files and rig_overlay.png (the rig drawn over the composite, for checking it by eye).
#include "output.hpp"

#include <cmath>
#include <filesystem>

#include <OpenImageIO/imageio.h>
#include <nlohmann/json.hpp>

#include "dyntex/formats/atomic_file.hpp"

namespace dyntex::examples {
namespace {

using ojson = nlohmann::ordered_json;

Status write_json(const std::string& path, const ojson& j) { return write_file_atomic(path, j.dump(2) + "\n"); }

/// An 8-bit PNG through OpenImageIO, straight alpha as given (no premultiplication on write).
Status write_png(const std::string& path, int w, int h, int channels, const std::uint8_t* pixels) {
    const std::string tmp = temporary_path_for(path);
    if (Status s = make_parent_dirs(path); !s) return s;
    auto out = OIIO::ImageOutput::create(tmp);
    if (!out) return Error{path, "", "cannot create a PNG writer: " + OIIO::geterror()};
    OIIO::ImageSpec spec(w, h, channels, OIIO::TypeDesc::UINT8);
    if (channels == 4) spec.attribute("oiio:UnassociatedAlpha", 1);
    spec.attribute("png:compressionLevel", 9);
    if (!out->open(tmp, spec) || !out->write_image(OIIO::TypeDesc::UINT8, pixels) || !out->close()) {
        std::filesystem::remove(tmp);
        return Error{path, "", "cannot write PNG: " + out->geterror()};
    }
    return commit_temporary(tmp, path);
}

ojson rig_json(const Example& ex) {
    const RigData& rig = ex.rig;
    ojson nodes = ojson::array(), bones = ojson::array(), groups = ojson::array();
    for (const Node& n : rig.nodes) {
        ojson j{{"name", n.name}, {"pos", {n.pos.x, n.pos.y}}};
        if (n.fixed) j["fixed"] = true;
        nodes.push_back(j);
    }
    for (const Bone& b : rig.bones) {
        ojson j{{"name", b.name}, {"from", b.from}, {"to", b.to}, {"group", rig.groups[static_cast<std::size_t>(b.group)].name},
                {"layer", rig.layer_names[static_cast<std::size_t>(b.layer)]}};
        if (b.rect) j["rect"] = {{"half_width", b.rect->half_width_px}, {"extend_start", b.rect->extend_start_px}, {"extend_end", b.rect->extend_end_px}};
        bones.push_back(j);
    }
    for (const PlantGroup& g : rig.groups) {
        ojson j{{"name", g.name}};
        if (ex.dynamics == "plant") {
            j["f0"] = g.f0_hz;
            j["tau0"] = g.tau0_s;
            j["A0"] = g.A0;
            if (g.representative_bone) j["representative"] = rig.bones[static_cast<std::size_t>(*g.representative_bone)].name;
            j["modes"] = g.modes;
            j["thickness_from_image"] = g.thickness_from_image;
        }
        groups.push_back(j);
    }
    return ojson{{"schema", "dyntex.rig"}, {"version", 1}, {"nodes", nodes}, {"bones", bones}, {"groups", groups}};
}

ojson shot_json(const Example& ex, const std::string& name, const ojson& layers) {
    ojson j{{"schema", "dyntex.shot"}, {"version", 1}, {"name", name}, {"layers", layers},
            {"layer_colorspace", "sRGB - Texture"}, {"background", {{"transparent", true}}},
            {"scale", {{"pixels_per_metre", ex.pixels_per_metre}, {"ground_y", ex.ground_y}}},
            {"rig", ex.name + ".rig.json"}, {"dynamics", ex.dynamics}};
    if (ex.dynamics == "plant")
        j["wind"] = {{"type", "stochastic"}, {"mean_speed", 3}, {"direction", 0}, {"turbulence", 0.3},
                     {"spectrum", {{"type", "kaimal"}, {"cutoff_hz", 0.2}, {"max_hz", 6}}}, {"correlation_length", 2},
                     {"direction_spread", 15}, {"seed", 1}, {"air_density", 1.2}};
    if (ex.dynamics == "walk")  // a drawn path across the picture with a turn (method.md 4)
        j["walk"] = {{"path", {{100, 671}, {650, 671}, {1000, 640}, {1200, 600}}}, {"speed", 1.3}, {"mass", 70}};
    j["solver"] = {{"method", "spectral"}, {"base_inertia", true}, {"error_px", 0.05}};
    j["loop"] = {{"period", 10}, {"fps", 24}, {"start_frame", 1001}};
    j["colour"] = {{"working_space", "ACEScg"}, {"output_space", "ACEScg"}, {"display", "sRGB"}, {"view", "Standard"}};
    j["outputs"] = {{"plates", "plates/{name}.####.exr"}, {"motion", "{name}.motion.json"}, {"gltf", "{name}.glb"},
                    {"usd", "{name}.usda"}, {"half", true}, {"compression", "zip"}, {"layer_parts", true},
                    {"motion_vectors", true}, {"shutter_angle", 0}, {"preview", false}};
    return j;
}

/// The composite with every bone drawn as a thin line and every node as a dot (fixed: blue).
std::vector<std::uint8_t> overlay(const Example& ex, const std::vector<std::uint8_t>& composite) {
    Raster r(ex.width, ex.height);
    for (int y = 0; y < ex.height; ++y)
        for (int x = 0; x < ex.width; ++x) {
            const std::uint8_t* s = &composite[(static_cast<std::size_t>(y) * static_cast<std::size_t>(ex.width) + static_cast<std::size_t>(x)) * 4];
            r.blend(x, y, {s[0] / 255.0, s[1] / 255.0, s[2] / 255.0}, 1.0);
        }
    StrokeStyle line;
    line.start = line.end = {1.0, 0.05, 0.6};
    line.edge_darken = 0;
    StrokeStyle rect = line;
    rect.start = rect.end = {1.0, 0.85, 0.0};
    for (const Bone& b : ex.rig.bones) {
        const glm::dvec2 a = ex.rig.nodes[static_cast<std::size_t>(b.from)].pos, e = ex.rig.nodes[static_cast<std::size_t>(b.to)].pos;
        if (b.rect) {  // the rectangle region's outline
            const glm::dvec2 d = (e - a) / std::max(1e-9, std::hypot(e.x - a.x, e.y - a.y));
            const glm::dvec2 n(-d.y, d.x);
            const glm::dvec2 p0 = a - b.rect->extend_start_px * d, p1 = e + b.rect->extend_end_px * d;
            const double hw = b.rect->half_width_px;
            r.stroke({{p0 + hw * n, 0.5}, {p1 + hw * n, 0.5}, {p1 - hw * n, 0.5}, {p0 - hw * n, 0.5}, {p0 + hw * n, 0.5}}, rect);
        }
        r.stroke({{a, 0.8}, {e, 0.8}}, line);
    }
    for (const Node& n : ex.rig.nodes) {
        StrokeStyle dot = line;
        dot.start = dot.end = n.fixed ? Rgb{0.1, 0.3, 1.0} : Rgb{1.0, 1.0, 1.0};
        r.stroke({{n.pos, n.fixed ? 3.0 : 1.6}, {n.pos + glm::dvec2(0.01, 0), n.fixed ? 3.0 : 1.6}}, dot);
    }
    const PsdLayer l = r.to_layer("overlay");  // opaque: covers the canvas
    std::vector<std::uint8_t> rgb;
    for (std::size_t i = 0; i < l.rgba.size(); i += 4) rgb.insert(rgb.end(), l.rgba.begin() + static_cast<long>(i), l.rgba.begin() + static_cast<long>(i) + 3);
    return rgb;
}

}  // namespace

Status write_example(const Example& ex, const std::string& root, bool overwrite_shots) {
    const std::string dir = (std::filesystem::path(root) / ex.name).string();
    const std::string base = dir + "/" + ex.name;
    PsdDocument doc;
    doc.width = ex.width;
    doc.height = ex.height;
    doc.layers = ex.layers;
    doc.composite = flatten_layers(doc);
    if (Status s = write_psd(base + ".psd", doc); !s) return s;

    ojson manifest_layers = ojson::array();
    for (const PsdLayer& l : ex.layers) {
        const std::string file = l.name + ".png";
        if (Status s = write_png(dir + "/layers/" + file, l.width, l.height, 4, l.rgba.data()); !s) return s;
        manifest_layers.push_back({{"name", l.name}, {"file", file}, {"x", l.x}, {"y", l.y}, {"visible", l.visible},
                                   {"opacity", l.opacity}, {"group", ""}});
    }
    const ojson manifest{{"schema", "dyntex.layers"}, {"version", 1}, {"canvas", {ex.width, ex.height}},
                         {"colorspace", "sRGB - Texture"}, {"layers", manifest_layers}};
    if (Status s = write_json(dir + "/layers/manifest.json", manifest); !s) return s;
    if (Status s = write_json(base + ".rig.json", rig_json(ex)); !s) return s;
    // Shot files are a starting point that other rooms edit (the person's walk): written only
    // where none exists yet, unless asked to overwrite.
    const auto shot = [&](const std::string& path, const ojson& j) -> Status {
        if (!overwrite_shots && std::filesystem::exists(path)) return {};
        return write_json(path, j);
    };
    if (Status s = shot(base + ".shot.json", shot_json(ex, ex.name, {{"psd", ex.name + ".psd"}})); !s) return s;
    if (Status s = shot(base + "_manifest.shot.json", shot_json(ex, ex.name + "_manifest", {{"manifest", "layers/manifest.json"}})); !s)
        return s;
    const std::vector<std::uint8_t> rgb = overlay(ex, doc.composite);
    return write_png(dir + "/rig_overlay.png", ex.width, ex.height, 3, rgb.data());
}

}  // namespace dyntex::examples
