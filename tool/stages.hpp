#pragma once
// The stages `dyntex run` chains. Each is implemented beside the subcommand that exposes it alone
// (cmd_bake.cpp, cmd_render.cpp, cmd_export.cpp), so `run` and the single commands share one path.
#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

#include "command.hpp"
#include "dyntex/core/motion.hpp"
#include "dyntex/core/shot.hpp"

namespace dyntex {
struct ExportScene;  // dyntex/formats/export_scene.hpp
}

namespace dyntex::tool {

struct BakeRequest {
    std::string solver;           ///< "", "spectral" or "superposition" ("" = the shot's)
    bool no_base_inertia = false;
    double error_px = -1;         ///< <= 0: the shot's
};

struct BakeOutcome {
    Motion motion;
    nlohmann::json facts;         ///< what the bake measured; stored in the motion file
};

/// Simulates the shot's dynamics (plant, walk or rest) into a Motion. Prints its figures.
Result<BakeOutcome> bake_stage(const ShotData& shot, const BakeRequest& request, const GlobalOptions& g);

struct ShotScene;

struct RenderRequest {
    std::string pattern;          ///< plate path with #### or %04d ("" = the shot's outputs.plates)
    std::string frames;           ///< "1001-1240", "1001-1240x2", "1001,1005" ("" = one loop)
    bool rest = false;            ///< render the rest pose (motion vectors off)
    bool half = false, full_float = false;  ///< override the shot's outputs.half
    std::string compression;      ///< "" = the shot's
    double dwa_level = -1;        ///< dwaa/dwab level; <= 0 = the shot's outputs.dwa_level
    int zip_level = 0;            ///< deflate level 1-9 (zip, zips, dwaa, dwab); 0 = the shot's outputs.zip_level
    bool aces_container = false;  ///< ACES containers (SMPTE ST 2065-4), or the shot's outputs.aces_container
    std::vector<std::string> metadata;  ///< "NAME=VALUE" plate attributes, over the shot's outputs.metadata
    bool cryptomatte = false;     ///< Cryptomatte ID mattes (the shot's ranks, else 6)
    int cryptomatte_ranks = 0;    ///< > 0: this many ranks (implies cryptomatte)
    bool single_part = false;
    bool no_motion_vectors = false;
    bool layer_vectors = false;   ///< each layer part's own vectors too (or the shot's outputs.layer_vectors)
    double shutter = -1;          ///< degrees; < 0 = the shot's
    int shutter_samples = 0;      ///< sharp frames a blurred plate is the mean of; 0 = the shot's
    double shutter_offset = -2;   ///< -1..1 about the frame time; < -1 = the shot's
    bool skip_existing = false;
    bool dry_run = false;         ///< say which frames would be rendered, and why; write nothing
    bool preview = false;
    bool preview_gif = false;     ///< the previews as one animated GIF too (implies preview)
    bool burn_in = false;         ///< the shot's name and frame number on the previews (implies preview)
    std::string display, view;    ///< the previews' OCIO display and view over the shot's ("": the shot's;
                                  ///< a display alone takes its default view)
    std::string look;             ///< the previews' OCIO looks over the shot's colour.look ("": the shot's)
    bool drop_frame = false;      ///< drop-frame time code (or the shot's outputs.drop_frame)
    std::string timecode;         ///< the start frame's time code, over the shot's outputs.timecode
    double scale = 1.0;           ///< output px per canvas px (a proxy render: 0.5)
    int overscan = -1;            ///< canvas px drawn beyond each canvas edge; < 0 = the shot's outputs.overscan
    std::uint64_t memory_limit = 0;  ///< bytes the whole process may use (0 = what the system has available)
};

/// Registers on `cmd` the plate options that `render` and `run` share, from --frames to the
/// previews' --look, into `r`, each in its --help group ("Frames", "Plates", "Previews");
/// returns their names (run makes each exclude --no-plates).
std::vector<std::string> add_plate_options(CLI::App* cmd, RenderRequest& r);

/// What the previews are seen through: the OCIO display, view and looks.
struct PreviewLook {
    std::string display, view, look;
};
/// Whether previews are made: --preview, --preview-gif or --burn-in, or the shot's outputs.
bool wants_previews(const ShotData& shot, const RenderRequest& req);
/// --display, --view or --look when no previews are made: a usage error, since they would change
/// nothing (the plates are never seen through a display, view or look).
Status preview_options_apply(const ShotData& shot, const RenderRequest& req);
/// The shot's, or the request's --display, --view, --look over them (a display alone takes its
/// default view), checked (with `from`, that OCIO can make the transform from that space): the
/// shot's error at /colour/..., or a usage error naming the option.
Result<PreviewLook> preview_look(const ShotData& shot, const ColourConfig& cc, const RenderRequest& req, const std::string& from);

/// The request's own problems, found from the shot and its colour config alone (no layers, no
/// motion): a clash with an ACES container, a codec, level, time code, --metadata, shutter option
/// or --frames list that cannot be, and the preview options. `run` checks them before it bakes,
/// so a typo costs nothing and leaves no motion file; render_stage() checks them first.
Status plate_request_usable(const ShotData& shot, const ColourConfig& cc, const RenderRequest& req);

/// Renders `motion` into the shot's EXR plates (and PNG previews when asked). With
/// `release_layers` the scene's layer pixels (and the file's flattened picture) are freed once
/// the renderer holds its own textures: for a caller that needs them no more (`render`; `run`
/// still exports them).
Status render_stage(ShotScene& scene, const Motion& motion, const RenderRequest& req, const GlobalOptions& g,
                    bool release_layers = false);

struct ExportRequest {
    std::string output;           ///< .glb, .gltf, .usda or .usdz
    bool rest = false;            ///< the rig without animation
    std::string usd_mode = "skel";  ///< "skel" or "pointcache"
    std::string dump_points;      ///< test hook: JSON of dyntex's own deformed points
};

/// Writes the shot's rig, card meshes and (unless rest) the loop of `motion` to glTF or USD.
Status export_stage(const ShotScene& scene, const Motion* motion, const ExportRequest& req, const GlobalOptions& g);
/// The same from an ExportScene built once (export_scene_from_shot): `run` converts the layer
/// textures once for its glTF and USD outputs. `req.rest` is the scene's own rest_only then.
Status export_stage(const ExportScene& scene, const ExportRequest& req, const GlobalOptions& g);

}  // namespace dyntex::tool
