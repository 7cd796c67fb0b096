#pragma once
// ShotData: one job, as the shot file describes it (schemas/shot.schema.json). Paths are
// absolute (the loader resolves them against the shot file's folder).
#include <cmath>
#include <optional>
#include <map>
#include <string>
#include <vector>

#include "dyntex/core/rig.hpp"
#include "dyntex/core/status.hpp"
#include "dyntex/core/walk_params.hpp"
#include "dyntex/core/wind_params.hpp"

namespace dyntex {

enum class LayerSource { Psd, Manifest, MultipartExr };
enum class Dynamics { Plant, Walk, Rest };
enum class PeriodicSolver { Spectral, Superposition };

struct Background {
    bool key = false;            ///< false: transparent background
    float key_rgb[3] = {0, 0, 0};  ///< 0..1, in the file's encoding
    float tolerance = 0.02f;     ///< 0..1 per channel
};

struct ShotData {
    std::string shot_file;         ///< the file this came from
    /// The command line's changes to it (`--set /wind/seed=2`), as given, in order.
    std::vector<std::string> overrides;
    std::string name;
    LayerSource layer_source = LayerSource::Psd;
    std::string layers_path;
    std::string layer_colorspace = "sRGB - Texture";  ///< declared colour space of 8-bit art
    /// The shot names layer_colorspace: it then wins over a profile embedded in the file.
    bool layer_colorspace_set = false;
    Background background;
    std::string rig_path;          ///< empty when the rig is inline
    RigData rig;
    double pixels_per_metre = 500;  ///< px/m: the picture's scale
    double ground_y_px = -1;        ///< px: ground line for automatic roots; <0 = layer bottoms

    Dynamics dynamics = Dynamics::Plant;
    WindParams wind;
    WalkParams walk;
    PeriodicSolver solver = PeriodicSolver::Spectral;
    bool base_inertia = true;       ///< include the parent's base acceleration on child branches
    double error_px = 0.05;         ///< px: Fourier compression bound at plate resolution

    double period = 10.0;           ///< s, loop length
    double fps = 24.0;
    int start_frame = 1001;

    std::string ocio_config;        ///< empty: $OCIO, else dyntex's bundled config
    std::string working_space = "ACEScg";
    std::string output_space = "ACEScg";
    /// colour.blend "painting": layers are filtered and composited in the space their art is
    /// encoded in (layer_colorspace), as painting programs blend, instead of in linear light; the
    /// plates are still written in output_space.
    bool blend_painting = false;
    std::string display = "sRGB";
    std::string view = "Standard";
    std::string look;               ///< OCIO looks for previews, replacing the view's own ("": the view's)

    struct Outputs {
        std::string directory;      ///< absolute; default <current folder>/out/<name>
        std::string plates = "plates/{name}.####.exr";
        std::string motion = "{name}.motion.json";
        std::string gltf = "{name}.glb";
        std::string usd = "{name}.usda";
        bool half = true;
        std::string compression = "zip";
        double dwa_level = 45;      ///< the dwaa/dwab quantisation level (unused by other codecs)
        int zip_level = 4;          ///< deflate level 1-9 of zip, zips, dwaa, dwab (lossless: size against write time)
        bool layer_parts = true;
        bool motion_vectors = true;
        bool layer_vectors = false; ///< also each layer part's own motion vectors
        double shutter_angle = 0;   ///< degrees; 0 = no motion blur
        int shutter_samples = 8;    ///< with a shutter: the sharp frames a plate is the mean of
        double shutter_offset = 0;  ///< with a shutter: -1 closes at the frame time, 0 centred, 1 opens at it
        bool preview = false;
        bool preview_gif = false;   ///< also an animated GIF of the previews, for checking the loop by eye
        bool preview_burn_in = false;  ///< the shot's name and frame number on the previews
        bool drop_frame = false;    ///< SMPTE drop-frame time code (29.97 and 59.94 fps only)
        std::string timecode;       ///< the start frame's time code ("01:00:00:00"; "": the frame number's)
        int overscan = 0;           ///< canvas px the plates reach beyond each canvas edge (0..4096)
        bool aces_container = false;  ///< plates as ACES containers (SMPTE ST 2065-4): ACES2065-1 half RGBA
        std::map<std::string, std::string> metadata;  ///< extra string attributes in every plate header
        int cryptomatte = 0;        ///< Cryptomatte ID mattes of the layers: ranks a pixel (0: none; true = 6)
    } outputs;
};

/// Cryptomatte's suggested ranks a pixel (specification 1.2): outputs.cryptomatte true, render --cryptomatte.
constexpr int kDefaultCryptomatteRanks = 6;

/// Whether `fps` is one of the rates SMPTE drop-frame time code is made for: 30000/1001 (29.97)
/// and 60000/1001 (59.94).
inline bool drop_frame_rate(double fps) {
    return std::abs(fps - 30000.0 / 1001) < 1e-3 || std::abs(fps - 60000.0 / 1001) < 1e-3;
}
/// Why a loop of `fps` cannot have drop-frame time code (the shot's and the command line's
/// message), or "" when it can.
inline std::string drop_frame_refusal(double fps) {
    if (drop_frame_rate(fps)) return {};
    return "drop-frame time code exists at 29.97 and 59.94 fps (30000/1001, 60000/1001), and the loop runs at " +
           figure(fps, 6) + " fps";
}

}  // namespace dyntex
