// dyntex render SHOT --motion X.motion.json [--frames 1001-1240|1001-1240x2|1001,1005]
//   [-o plates/shot.####.exr] [--rest] [--half|--float] [--compression zip|zips|piz|rle|dwaa|dwab|b44|b44a|pxr24|none]
//   [--dwa-level L] [--zip-level N] [--aces-container] [--metadata NAME=VALUE ...] [--cryptomatte] [--cryptomatte-ranks N]
//   [--single-part] [--no-motion-vectors] [--layer-vectors] [--shutter DEG [--shutter-samples N] [--shutter-offset O]] [--skip-existing] [--dry-run] [--preview]
//   [--preview-gif] [--burn-in] [--display D] [--view V] [--look L] [--scale F] [--overscan PX]
//   [--ocio-config PATH]
// Renders the shot's card meshes under the motion into colour-managed multi-part EXR plates.
#include <algorithm>
#include <atomic>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <mutex>
#include <optional>
#include <set>

#include "command.hpp"
#include "system_memory.hpp"
#include "dyntex/formats/atomic_file.hpp"
#include "dyntex/formats/colour.hpp"
#include "dyntex/formats/layer_stack_io.hpp"
#include "dyntex/formats/plate_writer.hpp"
#include "dyntex/formats/shot_json.hpp"
#include "dyntex/render/render_key.hpp"
#include "dyntex/render/renderer.hpp"
#include "dyntex/rig/regions.hpp"
#include "shot_scene.hpp"
#include "stages.hpp"

namespace dyntex::tool {

namespace {

namespace fs = std::filesystem;

struct RenderArgs {
    std::string shot, motion, ocio_config;
    bool rest = false;
    RenderRequest request;
};

// More frames than this in one render is a typo, not a shot.
constexpr long kMaxFrames = 1000000;

// The plates' shutter angle (degrees): the request's over the shot's. A rest render has nothing
// to blur: the shot's shutter would draw the same frame N times.
double shutter_angle_of(const ShotData& shot, const RenderRequest& a) {
    return a.rest ? 0.0 : a.shutter >= 0 ? a.shutter : shot.outputs.shutter_angle;
}

int run_render(const RenderArgs& a, const GlobalOptions& g) {
    // Plates are OpenEXR: a pattern ending otherwise would name EXR files .png or .tif.
    if (const std::string& p = a.request.pattern; !p.empty()) {
        if (lower_extension(p) != ".exr") return report(Error{"", "-o " + p, "plates are OpenEXR files: end the pattern in .exr", 2});
    }
    Result<std::string> path = a.rest ? Result<std::string>(std::string()) : motion_to_read(a.motion, a.shot, g);
    if (!path) return report(path.error());
    Result<ShotScene> scene = load_shot_scene(g, a.shot, a.ocio_config);
    if (!scene) return report(scene.error());
    scene_notes(g, *scene);
    Motion motion;
    if (a.rest) {
        motion.source = "rest";
        motion.period = scene->shot.period;
        motion.fps = scene->shot.fps;
    } else {
        Result<Motion> m = load_motion_for(*path, scene->shot.rig);
        if (!m) return report(m.error());
        if (const std::string note = motion_loop_note(m.value(), scene->shot, *path); !note.empty()) info(g, "note: " + note);
        motion = std::move(m.value());
    }
    RenderRequest request = a.request;
    request.rest = a.rest;
    if (Status s = render_stage(scene.value(), motion, request, g, true); !s) return report(s.error());
    return 0;
}

}  // namespace

bool wants_previews(const ShotData& shot, const RenderRequest& a) {
    return a.preview || a.preview_gif || a.burn_in || shot.outputs.preview || shot.outputs.preview_gif ||
           shot.outputs.preview_burn_in;
}

Status preview_options_apply(const ShotData& shot, const RenderRequest& a) {
    if (wants_previews(shot, a)) return {};
    for (const auto& [option, value] : {std::pair{"--display", &a.display}, {"--view", &a.view}, {"--look", &a.look}})
        if (!value->empty())
            return Error{"", std::string(option) + " " + *value,
                         "applies to the previews: add --preview (or --preview-gif, --burn-in); the plates are never "
                         "seen through a display, view or look",
                         2};
    return {};
}

Result<PreviewLook> preview_look(const ShotData& shot, const ColourConfig& cc, const RenderRequest& a, const std::string& from) {
    PreviewLook pl;
    pl.display = a.display.empty() ? shot.display : a.display;
    pl.view = a.view.empty() ? (a.display.empty() ? shot.view : cc.default_view(pl.display)) : a.view;
    pl.look = a.look.empty() ? shot.look : a.look;
    if (a.display.empty() && a.view.empty() && a.look.empty()) {
        if (Status st = check_shot_previews(shot, cc); !st) return st.error();
    } else if (Status st = cc.check_display_view(pl.display, pl.view, from, pl.look); !st) {
        const std::string& w = st.error().where;
        return Error{"", w == "/colour/look" ? "--look " + pl.look : w == "/colour/view" ? "--view " + pl.view : "--display " + pl.display,
                     st.error().message, 2};
    }
    return pl;
}

// px: the preview GIF's largest width (a quick look that a browser or chat plays at once).
constexpr int kPreviewGifWidth = 640;

Status plate_request_usable(const ShotData& shot, const ColourConfig& cc, const RenderRequest& a) {
    if (Status st = preview_options_apply(shot, a); !st) return st;
    // An ACES container (SMPTE ST 2065-4) holds ACES2065-1 half RGB(A), uncompressed, and no
    // other channels: it sets the space, the codec and the layout, so asking for another on the
    // command line is a usage error. (The shot's own half/compression/parts are overridden.)
    const bool aces = a.aces_container || shot.outputs.aces_container;
    if (aces) {
        std::string clash;
        if (a.full_float) clash = "--float";
        else if (!a.compression.empty() && a.compression != "none") clash = "--compression " + a.compression;
        else if (a.dwa_level > 0) clash = "--dwa-level";
        else if (a.zip_level > 0) clash = "--zip-level";
        else if (a.layer_vectors) clash = "--layer-vectors";
        else if (a.cryptomatte || a.cryptomatte_ranks > 0) clash = "--cryptomatte";
        if (!clash.empty())
            return Error{"", "--aces-container",
                         "an ACES container (SMPTE ST 2065-4) is half RGBA, uncompressed, the composite only: not with " + clash,
                         2};
        if (cc.space_name("aces_interchange").empty())
            return Error{cc.path(), "aces_interchange",
                         "an ACES container holds ACES2065-1, and this OCIO config has no aces_interchange role naming it"};
    }
    Result<PlateCompression> comp =
        parse_plate_compression(aces ? "none" : a.compression.empty() ? shot.outputs.compression : a.compression);
    if (!comp) {
        Error e = comp.error();
        e.exit_code = a.compression.empty() ? 1 : 2;
        if (a.compression.empty()) e.file = shot.shot_file;
        return e;
    }
    // The level is a DWA codec's: asked for with another codec it would do nothing, so say so.
    if (a.dwa_level > 0 && !is_dwa(comp.value()))
        return Error{"", "--dwa-level", "applies to the dwaa and dwab compressions, not " + to_string(comp.value()), 2};
    // Likewise the deflate level, which only the codecs that deflate read.
    if (a.zip_level > 0 && !uses_zip_level(comp.value()))
        return Error{"", "--zip-level", "applies to the zip, zips, dwaa and dwab compressions, not " + to_string(comp.value()), 2};
    const bool drop_frame = a.drop_frame || shot.outputs.drop_frame;
    if (drop_frame)
        if (Status st = drop_frame_usable(shot.fps); !st) return st;
    if (const std::string& tc = a.timecode.empty() ? shot.outputs.timecode : a.timecode; !tc.empty()) {
        if (Result<long long> n = parse_timecode(tc, shot.fps, drop_frame); !n) {
            if (a.timecode.empty()) return Error{shot.shot_file, "/outputs/timecode", n.error().message};
            return Error{"", "--timecode " + tc, n.error().message, 2};
        }
    }
    for (const auto& [name, value] : shot.outputs.metadata)
        if (const std::string why = plate_attribute_problem(name); !why.empty())
            return Error{shot.shot_file, "/outputs/metadata/" + name, why};
    // The command line's over the shot's; one name given twice on it is a typo, not an order.
    std::map<std::string, std::string> given;
    for (const std::string& item : a.metadata) {
        const std::size_t eq = item.find('=');
        const std::string name = item.substr(0, eq);
        if (eq == std::string::npos) return Error{"", "--metadata " + item, "give NAME=VALUE", 2};
        if (const std::string why = plate_attribute_problem(name); !why.empty()) return Error{"", "--metadata " + item, why, 2};
        if (const auto [it, fresh] = given.emplace(name, item); !fresh)
            return Error{"", "--metadata " + item, "'" + name + "' is given twice (--metadata " + it->second + " before it)", 2};
    }
    // The samples and the offset are the blur's: asked for without a shutter they would do
    // nothing, so say so.
    const bool blurred = shutter_angle_of(shot, a) > 0;
    if (a.shutter_samples > 0 && !blurred)
        return Error{"", "--shutter-samples", "applies to a motion-blurred render: give --shutter (or the shot's outputs.shutter_angle) above 0", 2};
    if (a.shutter_offset >= -1 && !blurred)
        return Error{"", "--shutter-offset", "applies to a motion-blurred render: give --shutter (or the shot's outputs.shutter_angle) above 0", 2};
    if (!a.frames.empty())
        if (Result<std::vector<long>> f = parse_frame_list(a.frames, "--frames", kMaxFrames); !f) return f.error();
    return {};
}

Status render_stage(ShotScene& scene, const Motion& motion, const RenderRequest& a, const GlobalOptions& g, bool release_layers) {
    const ShotData& shot = scene.shot;
    const ColourConfig* cc = &scene.colour;
    // The request's own problems first (run has checked them before its bake already).
    if (Status st = plate_request_usable(shot, *cc, a); !st) return st;
    const bool aces = a.aces_container || shot.outputs.aces_container;
    std::string out_space = shot.output_space;
    if (aces) {
        out_space = cc->space_name("aces_interchange");  // there (plate_request_usable())
        info(g, "render: ACES containers (SMPTE ST 2065-4): " + out_space +
                    ", R, G, B, A half, uncompressed, the composite only, no motion vectors");
    }
    // Rendering is linear (bilinear sampling, coverage sums, "over"), so in a scene-linear output
    // space converting the layers once here equals converting every plate. In a display-referred
    // one (e.g. "sRGB - Texture" plates) the renderer would then blend encoded values (a soft edge
    // over a light background would come out darker), so there the frames are rendered in the
    // working space and each plate is encoded as it is written (encode_plates). The same when the
    // layers are in an encoded space themselves (colour.blend "painting"): the plates are converted
    // from it, unpremultiplied around its curve.
    // The layers in the output space are a copy only when they need converting (the shot's own
    // stack stays as loaded, for `run`'s exports).
    const bool encode_plates = out_space != scene.stack.working_space &&
                               (!cc->is_scene_linear(out_space) || !cc->is_scene_linear(scene.stack.working_space));
    std::optional<LayerStack> in_output;
    if (out_space != scene.stack.working_space && !encode_plates) {
        in_output = scene.stack;
        for (Layer& l : in_output->layers)
            if (Status s = cc->convert(l.image, in_output->working_space, out_space); !s)
                return Error{shot.shot_file, "layer '" + l.name + "'", s.error().message};
        in_output->working_space = out_space;
    }
    const LayerStack& stack = in_output ? *in_output : scene.stack;
    const CardSet& cards = scene.cards;
    // Frames: default one loop (or a walk to its end pose) from the shot's start frame.
    const double fps = shot.fps;
    const long motion_frames = motion_frame_count(motion.period, fps, motion.periodic);
    std::vector<int> frames;
    if (a.frames.empty()) {
        for (long i = 0; i < motion_frames; ++i) frames.push_back(shot.start_frame + static_cast<int>(i));
    } else {
        const std::vector<long> f = parse_frame_list(a.frames, "--frames", kMaxFrames).value();  // usable (above)
        frames.assign(f.begin(), f.end());  // each an int (parse_frame_list)
    }
    // A loop wraps by integer frame arithmetic, so frame first + N renders exactly frame first.
    // A period that is not a whole number of frames (10.01 s at 24 fps) is played in N =
    // round(period x fps) frames of period / N each, as the glTF and USD exports key it: the
    // plates still close, the motion runs 0.1 % faster or slower. (Frame k was at k / fps, so
    // the loop jumped at its wrap.)
    const bool periodic = motion.periodic;
    const bool whole_loop = periodic && std::abs(motion.period * fps - static_cast<double>(motion_frames)) < 1e-6;
    auto time_of_frame = [&](int frame) {
        long k = frame - shot.start_frame;
        if (periodic) k = ((k % motion_frames) + motion_frames) % motion_frames;
        return whole_loop || !periodic ? static_cast<double>(k) / fps
                                       : static_cast<double>(k) * motion.period / static_cast<double>(motion_frames);
    };
    if (periodic && !whole_loop)
        info(g, "note: the loop of " + figure(motion.period, 6) + " s is " + figure(motion.period * fps, 6) + " frames at " +
                    figure(fps, 6) + " fps: it is played in " + count(motion_frames, "frame", "frames") + " of 1/" +
                    figure(static_cast<double>(motion_frames) / motion.period, 6) + " s, so that it closes" +
                    (motion.source == "walk" ? std::string(" (a gait cycle's length follows its cadence)")
                                             : std::string(" (a loop.period of a whole number of frames keeps its pace)")));
    // A walk does not loop: frames before it or after it hold its first or last pose. Its last
    // frame, the first at or after its end, shows the end pose (motion_frame_count()).
    if (!periodic && motion.period > 0) {
        const long last = motion_frames - 1;
        long before = 0, after = 0;
        for (int f : frames) {
            before += f < shot.start_frame;
            after += f - shot.start_frame > last;
        }
        if (before + after > 0)
            info(g, "note: " + count(before + after, "frame lies", "frames lie") + " outside the " + motion.source + " (frames " +
                        std::to_string(shot.start_frame) + " to " + std::to_string(shot.start_frame + last) + ", " +
                        figure(motion.period, 6) + " s): " + (before + after == 1 ? "it holds" : "they hold") + " its " +
                        (after == 0 ? "first" : before == 0 ? "last" : "first or last") + " pose");
    }

    std::string pattern = a.pattern;
    if (pattern.empty()) pattern = shot_plates_path(shot);
    pattern = with_frame_token(pattern);  // messages name the files written

    PlateOptions po;
    po.half = aces || (a.full_float ? false : (a.half ? true : shot.outputs.half));
    po.compression =
        parse_plate_compression(aces ? "none" : a.compression.empty() ? shot.outputs.compression : a.compression).value();
    po.dwa_level = a.dwa_level > 0 ? static_cast<float>(a.dwa_level) : static_cast<float>(shot.outputs.dwa_level);
    po.zip_level = a.zip_level > 0 ? a.zip_level : shot.outputs.zip_level;
    po.single_part = aces || a.single_part || !shot.outputs.layer_parts;
    po.motion_vectors = !aces && !a.no_motion_vectors && shot.outputs.motion_vectors && !a.rest;
    po.aces_container = aces;
    po.layer_vectors = po.motion_vectors && !po.single_part && (a.layer_vectors || shot.outputs.layer_vectors);
    po.fps = fps;
    po.drop_frame = a.drop_frame || shot.outputs.drop_frame;
    // The edit's time code: the start frame's label, each later frame one more.
    if (const std::string& tc = a.timecode.empty() ? shot.outputs.timecode : a.timecode; !tc.empty())
        po.timecode_offset = parse_timecode(tc, fps, po.drop_frame).value() - shot.start_frame;
    po.colour_space = out_space;
    if (Result<std::array<float, 8>> ch = cc->chromaticities(out_space)) po.chromaticities = ch.value();
    po.software = std::string("dyntex ") + DYNTEX_VERSION;
    // The pipeline's own attributes: the shot's, then --metadata NAME=VALUE over them.
    for (const auto& [name, value] : shot.outputs.metadata) po.metadata[name] = value;
    for (const std::string& item : a.metadata) {
        const std::size_t eq = item.find('=');
        po.metadata[item.substr(0, eq)] = item.substr(eq + 1);
    }

    // What the shot's outputs ask for and these plates cannot hold, because another setting (or
    // the command line) leaves it out: a note, so a shot template's choice does not vanish unsaid.
    if (shot.outputs.layer_vectors && !po.layer_vectors) {
        std::string why;
        if (aces) why = "ACES containers hold the composite alone";
        else if (po.single_part) why = std::string(a.single_part ? "--single-part" : "/outputs/layer_parts false") + " leaves out the layer parts";
        else if (a.rest) why = "a rest render has no motion";
        else why = std::string(a.no_motion_vectors ? "--no-motion-vectors" : "/outputs/motion_vectors false") + " leaves out the vectors";
        layer_notes(g, shot.shot_file, {"/outputs/layer_vectors: these plates have no layer vectors: " + why});
    }
    if (shot.outputs.cryptomatte > 0 && aces)
        layer_notes(g, shot.shot_file, {"/outputs/cryptomatte: these plates have no ID mattes: ACES containers hold the composite alone"});

    // Cryptomatte: each layer's matte under "<group path>/<layer name>" (a group's layers share
    // the prefix a Cryptomatte node's "<group path>/*" picks), in the composite part.
    po.cryptomatte_ranks = aces ? 0
                           : a.cryptomatte_ranks > 0 ? a.cryptomatte_ranks
                           : shot.outputs.cryptomatte > 0 ? shot.outputs.cryptomatte
                           : a.cryptomatte ? kDefaultCryptomatteRanks : 0;
    std::vector<float> layer_ids;
    if (po.cryptomatte_ranks > 0) {
        std::set<std::string> shown;
        for (const Layer& l : stack.layers) {
            const std::string name = l.group_path.empty() ? l.name : l.group_path + "/" + l.name;
            layer_ids.push_back(cryptomatte_id(name));
            if (l.visible && l.image.width > 0 && l.image.height > 0) shown.insert(name);
        }
        po.cryptomatte_names.assign(shown.begin(), shown.end());
    }

    render::RenderOptions ro;
    // The motion's time per plate: vectors (px per plate) and the shutter follow it.
    ro.fps = periodic && !whole_loop ? static_cast<double>(motion_frames) / motion.period : fps;
    ro.layer_images = !po.single_part;
    ro.motion_vectors = po.motion_vectors;
    ro.shutter_angle_deg = shutter_angle_of(shot, a);
    // A sharp render keeps the default sample count (its render key does not change with the shot's).
    if (ro.shutter_angle_deg > 0) {
        ro.blur_samples = a.shutter_samples > 0 ? a.shutter_samples : shot.outputs.shutter_samples;
        ro.shutter_offset = a.shutter_offset >= -1 ? a.shutter_offset : shot.outputs.shutter_offset;
    }
    ro.scale = a.scale;
    ro.overscan = a.overscan >= 0 ? a.overscan : shot.outputs.overscan;
    ro.id_matte_ranks = po.cryptomatte_ranks;
    ro.layer_ids = std::move(layer_ids);
    po.scale = a.scale;
    // A blurred plate says how.
    if (ro.shutter_angle_deg > 0) po.shutter = PlateShutter{ro.shutter_angle_deg, ro.shutter_offset, ro.blur_samples};
    if (!stack.groups.empty()) po.layer_groups_json = layer_groups_json(stack).dump();
    // What these plates are made of, for --skip-existing (before the layers' pixels are freed).
    po.render_key = plate_render_key(render::input_key(shot.rig, stack, cards, ro), render::motion_key(motion),
                                     shot.start_frame, periodic ? motion_frames : 0, cc->cache_id(), po);
    Result<render::Renderer> renderer = render::Renderer::create(shot.rig, stack, cards, ro);
    if (!renderer) {
        Error e = renderer.error();
        if (e.file.empty()) e.file = shot.shot_file;
        return e;
    }
    // The renderer holds its own textures: drop the copies nothing reads again (sizes and names
    // stay; at 4K the bamboo's layers are ~0.6 GB a copy).
    if (in_output)
        for (Layer& l : in_output->layers) l.image.pixels = std::vector<float>{};
    if (release_layers) {
        for (Layer& l : scene.stack.layers) l.image.pixels = std::vector<float>{};
        scene.stack.composite = ImageRGBA{};
    }

    std::vector<std::string> layer_names;
    for (const Layer& l : stack.layers)
        if (l.visible && l.image.width > 0 && l.image.height > 0) layer_names.push_back(l.name);
    PlateExpectation expect;
    expect.overscan = renderer->overscan();
    expect.width = renderer->width() - 2 * expect.overscan;  // the canvas, or a proxy's size
    expect.height = renderer->height() - 2 * expect.overscan;
    expect.part_names = plate_part_names(layer_names, po.single_part);
    expect.motion_vectors = po.motion_vectors;
    expect.layer_vectors = po.layer_vectors;
    expect.half = po.half;
    expect.aces_container = po.aces_container;
    expect.cryptomatte_ranks = po.cryptomatte_ranks;
    expect.render_key = po.render_key;

    std::vector<int> todo;
    int stale = 0, other_render = 0;
    // With --dry-run, why each frame would be rendered: no plate, one of another render, or a
    // damaged one (with the first such plate's problem).
    std::vector<int> missing, of_other, damaged;
    std::string first_damage;
    for (int f : frames) {
        // An interrupted render's temporaries (hidden, beside the plates) are cleared.
        const std::string path = expand_frame_pattern(pattern, f);
        if (!a.dry_run) stale += remove_stale_temporaries(path);
        if (a.skip_existing || a.dry_run) {
            if (fs::exists(path)) {
                const Status kept = check_plate(path, expect);
                if (kept && a.skip_existing) continue;
                const bool other = !kept && kept.error().where == "dyntex:renderKey";
                other_render += other;
                if (kept || other) of_other.push_back(f);  // without --skip-existing a good plate is rendered again too
                else {
                    damaged.push_back(f);
                    if (first_damage.empty()) first_damage = kept.error().to_string();
                }
            } else {
                missing.push_back(f);
            }
        }
        todo.push_back(f);
    }
    if (a.dry_run) {
        // The frames as a --frames list on stdout (for a farm to hand back), the reasons on stderr.
        auto why = [&](const std::vector<int>& fs_, const std::string& what) {
            if (!fs_.empty()) info(g, "render --dry-run: " + count(static_cast<long>(fs_.size()), "frame", "frames") + " " + what + ": " +
                                          frame_list_text(fs_));
        };
        why(missing, "without a plate");
        why(damaged, "with a damaged or incomplete plate (" + first_damage + ")");
        why(of_other, a.skip_existing ? "with a plate of other inputs or options" : "with a plate (rendered again without --skip-existing)");
        info(g, "render --dry-run: would render " + count(static_cast<long>(todo.size()), "frame", "frames") + " of " +
                    std::to_string(frames.size()) + "; nothing written");
        if (!todo.empty()) std::cout << frame_list_text(todo) << "\n";
        return {};
    }
    if (stale > 0)
        info(g, "render: removed " + count(stale, "temporary file", "temporary files") + " an interrupted render left");
    if (todo.size() < frames.size())
        info(g, "render: " + count(static_cast<long>(frames.size() - todo.size()), "complete plate", "complete plates") +
                     " kept (--skip-existing)");
    if (other_render > 0)
        info(g, "render: " + count(other_render, "plate was", "plates were") +
                    " made from other inputs or options (motion, layers, rig, shutter, ...) and " +
                    (other_render == 1 ? "is" : "are") + " rendered again");

    const bool preview_gif = a.preview_gif || shot.outputs.preview_gif;
    const bool burn_in = a.burn_in || shot.outputs.preview_burn_in;
    const bool preview = wants_previews(shot, a);
    // The previews' display, view and looks are checked before any frame is rendered.
    PreviewLook pl;
    if (preview) {
        Result<PreviewLook> p = preview_look(shot, *cc, a, out_space);
        if (!p) return p.error();
        pl = p.value();
    }
    const std::string &display = pl.display, &display_view = pl.view, &look = pl.look;
    // What makes a preview: its plate, the display, view and look, the burn-in (kept in each PNG).
    const std::string preview_key = po.render_key + " " + display + " / " + display_view + (look.empty() ? "" : " look " + look) +
                                    (burn_in ? " burn-in " + shot.name : "");
    // So is the burn-in's font: a missing one fails here, not after the first plate.
    if (burn_in) {
        std::vector<unsigned char> probe(64 * 32 * 4, 0);
        if (Status st = burn_in_text(probe, 64, 32, "1001"); !st) return st;
    }
    // preview/<plate file name>.png beside the plates.
    auto preview_png = [&](int frame) {
        const fs::path p(expand_frame_pattern(pattern, frame));
        return (p.parent_path() / "preview" / (p.stem().string() + ".png")).string();
    };
    auto display_rgba8 = [&](const ImageRGBA& composite, int frame, std::vector<unsigned char>& rgba8) -> Status {
        if (Status s = cc->to_display_rgba8(composite, out_space, display, display_view, rgba8, look); !s)
            return Error{shot.shot_file, "frame " + std::to_string(frame), s.error().message};
        if (burn_in)
            if (Status s = burn_in_text(rgba8, composite.width, composite.height, shot.name + "  " + std::to_string(frame)); !s)
                return Error{"", "frame " + std::to_string(frame), s.error().message};
        return {};
    };
    // Frames in flight each hold their buffers (frame_bytes), the encoded copies when the plates
    // are encoded, and the writer's half-float and vector planes (~24 bytes a pixel), plus a
    // quarter for the allocator: as many as fit in what the process may still take render at
    // once (the plates' bytes do not depend on how many).
    const int wanted = render::worker_count(g.threads, static_cast<long>(todo.size()));  // -j, or fewer frames
    const std::size_t npx = static_cast<std::size_t>(renderer->width()) * static_cast<std::size_t>(renderer->height());
    const std::size_t per_frame = (renderer->frame_bytes() * (encode_plates ? 2 : 1) + npx * 24) / 4 * 5;
    std::optional<std::uint64_t> budget = available_memory_bytes();
    if (a.memory_limit > 0) {
        const std::uint64_t used = resident_bytes().value_or(0);
        budget = a.memory_limit > used ? a.memory_limit - used : 0;
    }
    const int at_once = budget ? render::frames_at_once(wanted, per_frame, static_cast<std::size_t>(*budget)) : wanted;
    auto gb = [](double bytes) {
        char b[32];
        std::snprintf(b, sizeof b, "%.2f GB", bytes / 1e9);
        return std::string(b);
    };
    if (at_once < wanted)
        info(g, "render: " + count(at_once, "frame", "frames") + " at a time, not " +
                    std::to_string(wanted) + ": each holds ~" + gb(static_cast<double>(per_frame)) + " and " +
                    gb(static_cast<double>(*budget)) + " is left" + (a.memory_limit > 0 ? " under --memory-limit" : ""));
    else if (g.stats)
        info(g, "render: " + std::to_string(at_once) + " at a time, ~" + gb(static_cast<double>(per_frame)) + " each" +
                    (budget ? ", " + gb(static_cast<double>(*budget)) + " left" : std::string()));
    Progress progress(g, "render", static_cast<long>(todo.size()));
    std::atomic<long> done{0};
    std::mutex progress_mutex;
    Status st = render::render_frames(
        renderer.value(), motion, static_cast<long>(todo.size()),
        [&](long i) { return time_of_frame(todo[i]); },
        [&](long i, const render::FrameImage& f) -> Status {
            const int frame = todo[i];
            PlateOptions o = po;
            o.frame = frame;
            // In the output space: the frame itself, or its encoded copies (see encode_plates).
            const ImageRGBA* composite = &f.composite;
            std::vector<const ImageRGBA*> layer_images;
            for (const render::LayerFrame& lf : f.layers) layer_images.push_back(&lf.image);
            ImageRGBA encoded_composite;
            std::vector<ImageRGBA> encoded_layers;
            if (encode_plates) {
                auto encode = [&](const ImageRGBA& from, ImageRGBA& to, const std::string& what) -> Status {
                    to = from;
                    if (Status s = cc->convert(to, stack.working_space, out_space); !s)
                        return Error{shot.shot_file, "frame " + std::to_string(frame) + ", " + what, s.error().message};
                    return {};
                };
                if (Status s = encode(f.composite, encoded_composite, "composite"); !s) return s;
                composite = &encoded_composite;
                if (!po.single_part) {
                    encoded_layers.resize(f.layers.size());
                    for (std::size_t l = 0; l < f.layers.size(); ++l) {
                        if (Status s = encode(f.layers[l].image, encoded_layers[l], "layer '" + f.layers[l].name + "'"); !s)
                            return s;
                        layer_images[l] = &encoded_layers[l];
                    }
                }
            }
            PlateFrameView view;
            view.overscan = f.overscan;
            view.composite = composite;
            view.forward = &f.forward;
            view.backward = &f.backward;
            view.id_matte = &f.id_matte;
            if (!po.single_part)
                for (std::size_t l = 0; l < f.layers.size(); ++l) {
                    const render::LayerFrame& lf = f.layers[l];
                    view.layers.push_back({lf.name, lf.x, lf.y, layer_images[l], &lf.forward, &lf.backward,
                                           blend_mode_name(lf.blend), stack.layers[static_cast<std::size_t>(lf.layer)].group_path});
                }
            const std::string path = expand_frame_pattern(pattern, frame);
            if (Status s = write_plate(path, view, o); !s) return s;
            if (preview) {
                // The canvas: a preview leaves out the overscan, as a viewer of the plate's
                // display window does.
                const ImageRGBA canvas = f.overscan > 0 ? crop(*composite, f.overscan, f.overscan, f.width - 2 * f.overscan,
                                                               f.height - 2 * f.overscan)
                                                        : ImageRGBA{};
                const ImageRGBA& shown = f.overscan > 0 ? canvas : *composite;
                std::vector<unsigned char> rgba8;
                if (Status s = display_rgba8(shown, frame, rgba8); !s) return s;
                if (Status s = write_preview_png(preview_png(frame), shown.width, shown.height, rgba8, preview_key); !s)
                    return s;
            }
            std::lock_guard<std::mutex> lock(progress_mutex);
            progress.step(++done);
            return {};
        },
        at_once);
    progress.finish();
    if (!st) return st;
    info(g, "render: wrote " + count(static_cast<long>(todo.size()), "plate", "plates") + " to " + pattern);
    if (!preview) return {};
    // A plate kept by --skip-existing gets the preview it lacks, or one another display, view or
    // burn-in made, from the plate itself.
    // (The frames rendered above wrote theirs with this key: their PNGs are not opened again.)
    const std::set<int> rendered(todo.begin(), todo.end());
    std::vector<std::string> pngs;
    for (int frame : frames) {
        pngs.push_back(preview_png(frame));
        if (rendered.count(frame) || (fs::exists(pngs.back()) && preview_png_key(pngs.back()) == preview_key)) continue;
        auto plate = read_plate_composite(expand_frame_pattern(pattern, frame));
        if (!plate) return plate.error();
        std::vector<unsigned char> rgba8;
        if (Status s = display_rgba8(*plate, frame, rgba8); !s) return s;
        if (Status s = write_preview_png(pngs.back(), plate->width, plate->height, rgba8, preview_key); !s) return s;
    }
    if (preview_gif) {
        // preview/<plate name>.gif: the plate pattern's file name without its frame number.
        std::string name = fs::path(pattern).stem().string();
        if (std::size_t t0 = 0, t1 = 0; find_frame_token(name, t0, t1)) name = name.substr(0, t0);
        while (!name.empty() && (name.back() == '.' || name.back() == '_' || name.back() == '-')) name.pop_back();
        if (name.empty()) name = shot.name;
        // Part of the loop (a farm chunk, a test range) is named by its range, so that chunks do
        // not overwrite one another's GIF or the whole loop's.
        bool whole = static_cast<long>(frames.size()) == motion_frames;
        for (std::size_t i = 0; whole && i < frames.size(); ++i) whole = frames[i] == shot.start_frame + static_cast<int>(i);
        if (!whole) {
            const auto [lo, hi] = std::minmax_element(frames.begin(), frames.end());
            name += "." + std::to_string(*lo) + "-" + std::to_string(*hi);
        }
        const std::string gif = (fs::path(pattern).parent_path() / "preview" / (name + ".gif")).string();
        GifTiming timing;
        if (Status s = write_preview_gif(gif, pngs, fps, kPreviewGifWidth, &timing); !s) return s;
        info(g, "render: wrote " + gif + " (" + count(timing.frames, "frame", "frames") +
                    (timing.every > 1 ? ": one in " + std::to_string(timing.every) + " of " + figure(fps, 6) +
                                            " fps, shown at " + figure(100.0 / timing.delay_cs) +
                                            " a second, near the fastest a GIF plays"
                                      : std::string()) +
                    ")");
    }
    return {};
}


std::vector<std::string> add_plate_options(CLI::App* cmd, RenderRequest& r) {
    std::vector<std::string> names;
    auto put = [&](CLI::Option* o, const char* group) {
        o->group(group);
        names.push_back(o->get_name());
        return o;
    };
    put(cmd->add_option("--frames", r.frames,
                        "plates to render: 1001-1240, 1001-1240x2 or 1001,1005 (default: one loop from the start frame, or "
                        "a walk to its end pose)"),
        "Frames");
    put(cmd->add_flag("--skip-existing", r.skip_existing,
                      "keep plates that are already complete, valid and of this render's layout (parts, channels, half/float)"),
        "Frames");
    put(cmd->add_option("--memory-limit", r.memory_limit,
                        "the most memory this render may use, e.g. 8GB or 1500MB (default: what the system has available); "
                        "fewer frames render at once when -j of them would not fit")
            ->transform(CLI::AsSizeValue(true)),
        "Frames");
    auto* half = put(cmd->add_flag("--half", r.half, "half-float colour channels (default)"), "Plates");
    auto* flt = put(cmd->add_flag("--float", r.full_float, "32-bit float colour channels"), "Plates");
    half->excludes(flt);
    put(cmd->add_option("--compression", r.compression,
                        "EXR codec: zip (default), zips (one row a block), piz, rle, none (lossless); dwaa, dwab (at "
                        "--dwa-level), b44, b44a (half channels), pxr24 (lossy)")
            ->check(CLI::IsMember(plate_compression_names())),
        "Plates");
    put(cmd->add_option("--dwa-level", r.dwa_level,
                        "quantisation level of dwaa and dwab (default: the shot's outputs.dwa_level, else 45; higher is "
                        "smaller and lossier)")
            ->check(number_in(0.01, 1000)),
        "Plates");
    put(cmd->add_option("--zip-level", r.zip_level,
                        "deflate level of zip, zips, dwaa and dwab, 1 (fastest) to 9 (smallest) (default: the shot's "
                        "outputs.zip_level, else OpenEXR's 4); lossless, so the same pixels: level 1 writes the bamboo's "
                        "plates in ~0.7 of the time, 6 % larger")
            ->check(CLI::Range(1, 9)),
        "Plates");
    put(cmd->add_flag("--aces-container", r.aces_container,
                      "ACES image containers (SMPTE ST 2065-4) for archive and ACES deliveries: ACES2065-1 (the OCIO "
                      "aces_interchange role), R, G, B, A half, uncompressed, the composite only (or the shot's "
                      "outputs.aces_container)"),
        "Plates");
    auto* single = put(cmd->add_flag("--single-part", r.single_part, "the composite only, no per-layer parts"), "Plates");
    auto* no_mv = put(cmd->add_flag("--no-motion-vectors", r.no_motion_vectors, "leave out forward/backward motion vector channels"),
                      "Plates");
    put(cmd->add_flag("--layer-vectors", r.layer_vectors,
                      "also write each layer part's own motion vectors (<layer>.forward.u ...), to vector-blur a part on its own")
            ->excludes(single)
            ->excludes(no_mv),
        "Plates");
    put(cmd->add_flag("--cryptomatte", r.cryptomatte,
                      "Cryptomatte ID mattes of the layers in the composite part, 6 ranks a pixel (or the shot's "
                      "outputs.cryptomatte): each layer's matte named <group path>/<layer name>"),
        "Plates");
    put(cmd->add_option("--cryptomatte-ranks", r.cryptomatte_ranks, "Cryptomatte ranks a pixel, 1 to 16 (implies --cryptomatte)")
            ->check(CLI::Range(1, 16)),
        "Plates");
    put(cmd->add_option("--metadata", r.metadata,
                        "NAME=VALUE: a string attribute in every plate header (repeatable; over the shot's outputs.metadata), "
                        "e.g. --metadata studio:shot=sq010_sh020")
            ->allow_extra_args(false)  // one NAME=VALUE an occurrence, never the shot after it
            ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll),
        "Plates");
    put(cmd->add_option("--timecode", r.timecode,
                        "the start frame's SMPTE time code in the plates, e.g. 01:00:00:00 (the edit's; HH:MM:SS;FF "
                        "drop-frame), each later frame one more (or the shot's outputs.timecode; default: the frame number's)"),
        "Plates");
    put(cmd->add_flag("--drop-frame", r.drop_frame,
                      "SMPTE drop-frame time code in the plates (29.97 and 59.94 fps; or the shot's outputs.drop_frame)"),
        "Plates");
    put(cmd->add_option("--shutter", r.shutter, "motion blur shutter angle in degrees (0 = none)")->check(number_in(0, 360)),
        "Plates");
    put(cmd->add_option("--shutter-samples", r.shutter_samples,
                        "with --shutter: how many sharp frames over the shutter a blurred plate is the mean of (or the shot's "
                        "outputs.shutter_samples; default 8; more for fast motion)")
            ->check(CLI::Range(2, 256)),
        "Plates");
    put(cmd->add_option("--shutter-offset", r.shutter_offset,
                        "with --shutter: where the shutter lies about each frame's time, -1 to 1: 0 centred (default), 1 opens "
                        "at it, -1 closes at it (or the shot's outputs.shutter_offset)")
            ->check(number_in(-1, 1)),
        "Plates");
    put(cmd->add_option("--overscan", r.overscan,
                        "canvas px drawn beyond each canvas edge (data windows past the display window; or the shot's outputs.overscan)")
            ->check(CLI::Range(0, 4096)),
        "Plates");
    put(cmd->add_option("--scale", r.scale, "output px per canvas px, for a proxy render (0.5: half size; vectors in the plate's px)")
            ->check(number_in(0.01, 4)),
        "Plates");
    put(cmd->add_flag("--preview", r.preview, "also write display-referred PNGs (preview/ beside the plates)"), "Previews");
    put(cmd->add_flag("--preview-gif", r.preview_gif,
                      "also the previews as one looping animated GIF, preview/<plate name>.gif (implies --preview)"),
        "Previews");
    put(cmd->add_flag("--burn-in", r.burn_in,
                      "the shot's name and frame number in a corner of every preview, never in the plates (implies "
                      "--preview; or the shot's outputs.preview_burn_in)"),
        "Previews");
    put(cmd->add_option("--display", r.display,
                        "the previews' OCIO display, over the shot's colour.display (with its default view unless --view)"),
        "Previews");
    put(cmd->add_option("--view", r.view, "the previews' OCIO view, over the shot's colour.view"), "Previews");
    put(cmd->add_option("--look", r.look,
                        "the previews' OCIO looks (\"show_lut\", \"a, -b\"), in place of the view's own, over the shot's colour.look"),
        "Previews");
    return names;
}

void add_render_command(CLI::App& app, GlobalOptions& g) {
    auto* cmd = app.add_subcommand("render", "render the shot under a motion into multi-part OpenEXR plates");
    add_set_option(cmd, g);
    cmd->get_option("--set")->group("Shot");
    auto a = std::make_shared<RenderArgs>();
    cmd->add_option("shot", a->shot, "the shot file (*.shot.json)")->required();
    auto* motion_opt = cmd->add_option("--motion", a->motion,
                                       "motion file (*.motion.json) from dyntex bake (default: the shot's outputs.motion, where bake writes it)")
                           ->group("Frames");
    auto* rest = cmd->add_flag("--rest", a->rest, "render the rest pose (no motion needed)")->excludes(motion_opt)->group("Frames");
    cmd->add_option("-o,--output", a->request.pattern, "plate path pattern with #### or %04d (default: the shot's outputs.plates)")
        ->group("Frames");
    cmd->add_flag("--dry-run", a->request.dry_run,
                  "write nothing: print the frames this render would render as a --frames list (with --skip-existing, "
                  "those whose plate is missing, damaged or of other inputs), and why on stderr")
        ->group("Frames");
    add_plate_options(cmd, a->request);
    // Nothing moves at rest: no blur and no vectors to write.
    for (const char* motion_only : {"--shutter", "--shutter-samples", "--shutter-offset", "--layer-vectors"})
        cmd->get_option(motion_only)->excludes(rest);
    cmd->add_option("--ocio-config", a->ocio_config, "OpenColorIO config (default: the shot's, $OCIO, then dyntex's own)")
        ->group("Colour");
    cmd->callback([a, &g] { exit_status() = run_render(*a, g); });
}

}  // namespace dyntex::tool
