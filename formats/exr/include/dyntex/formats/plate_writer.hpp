#pragma once
// Plates: one OpenEXR file per frame, multi-part, colour-managed, with motion vectors.
//
// Layout (multi-part, the default):
//   part 0 "composite": R G B A (+ forward.u forward.v backward.u backward.v), data window =
//          display window = the canvas. A reader that ignores parts sees this picture.
//   part 1.. one per layer, named after the layer (sanitise_identifier(): as the glTF nodes and
//          USD prims are; "composite" is taken),
//          channels "<name>.R" "<name>.G" "<name>.B" "<name>.A" (so the names stay unique if
//          the parts are flattened into one), data window = the layer's drawn box; with
//          layer vectors (PlateOptions::layer_vectors) also "<name>.forward.u" "<name>.forward.v"
//          "<name>.backward.u" "<name>.backward.v": that layer's own vectors (below), so a
//          compositor can vector-blur a layer part on its own after grading it.
// Single-part: the composite part alone.
// Colour channels are half (or float on request); motion vectors are always float (data).
// ID mattes (PlateOptions::cryptomatte_ranks): Cryptomatte's float channels <type>00.R ... and
// its cryptomatte/<key>/... metadata in the composite part (cryptomatte.hpp).
// Header (every part): chromaticities and "oiio:ColorSpace" of the output space,
// framesPerSecond (a rational: 24/1, 24000/1001 for 23.976), timeCode (SMPTE, from the frame
// number at the rounded frame rate), "dyntex:frame" (int), "software", compression; the
// composite part also "dyntex:renderKey" (what made it: plate_render_key).
//
// Motion vectors (the convention Nuke's VectorBlur/Kronos use with "forward"/"backward"
// channel sets, Nuke's image y axis pointing UP): in pixels per frame,
//   forward.u  = x(t + 1 frame) - x(t)        (+ = moving right)
//   forward.v  = -(y(t + 1 frame) - y(t))     (+ = moving up the picture)
//   backward.u = x(t - 1 frame) - x(t),  backward.v = -(y(t - 1 frame) - y(t))
// where x, y are image pixel coordinates with y down. So a pixel at image (x, y) lands at
// (x + forward.u, y - forward.v) in the next frame.
//
// Every plate is written to a temporary name beside the target and renamed when complete.
#include <array>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "dyntex/core/image.hpp"
#include "dyntex/core/status.hpp"
#include "dyntex/formats/cryptomatte.hpp"

namespace dyntex {

/// OpenEXR's codecs (new ones are added at the end: the render key hashes the value).
/// Lossless: zip (16 rows a block, the default), zips (one row a block: what Nuke reads fastest
/// for scanline access), piz, rle, none. Lossy: dwaa (32 rows), dwab (256 rows), at
/// PlateOptions::dwa_level; b44, b44a (half channels only: float ones, the vectors, are kept
/// uncompressed); pxr24 (float rounded to 24 bits, half lossless).
enum class PlateCompression { Zip, Piz, Dwaa, None, Zips, Rle, Dwab, B44, B44a, Pxr24 };

/// The names parse_plate_compression() takes, in the order they are listed to users.
const std::vector<std::string>& plate_compression_names();
/// "zip" | "zips" | "piz" | "rle" | "dwaa" | "dwab" | "b44" | "b44a" | "pxr24" | "none".
Result<PlateCompression> parse_plate_compression(const std::string& name);
std::string to_string(PlateCompression c);
/// dwaa or dwab: the codecs PlateOptions::dwa_level applies to.
bool is_dwa(PlateCompression c);
/// OpenEXR's default DWA level (its "dwaCompressionLevel"): higher is smaller and lossier.
constexpr float kDefaultDwaLevel = 45.0f;
/// zip, zips, dwaa or dwab: the codecs that deflate and so take PlateOptions::zip_level
/// (OpenEXR 3.1's DWA deflates its non-colour channels and tables; pxr24 keeps zlib's own level).
bool uses_zip_level(PlateCompression c);
/// OpenEXR 3.1's default deflate level ("zipCompressionLevel", 1 fastest to 9 smallest).
constexpr int kDefaultZipLevel = 4;

/// A motion-blurred plate's shutter, as the plate writes it and read_plate_info() reads it back:
/// "dyntex:shutterAngle" (float, degrees), "dyntex:shutterOffset" (float, -1 to 1: where the
/// shutter lay about the frame's time) and "dyntex:shutterSamples" (int, the sharp frames the
/// plate is the mean of).
struct PlateShutter {
    double angle = 0, offset = 0;
    int samples = 0;
    bool operator==(const PlateShutter&) const = default;
};

struct PlateOptions {
    bool half = true;                      ///< colour channels as half; false = float
    PlateCompression compression = PlateCompression::Zip;
    /// DWA quantisation level (with dwaa or dwab; written as "dwaCompressionLevel"), > 0.
    float dwa_level = kDefaultDwaLevel;
    /// Deflate level, 1 to 9, of the codecs uses_zip_level() names. Lossless at every level:
    /// the pixels read back are the same, only the file's size and the time to write it change
    /// (one bamboo plate: level 1 writes in 0.71-0.84 of level 4's time, 6 % larger), so it is
    /// not part of the render key.
    int zip_level = kDefaultZipLevel;
    bool single_part = false;              ///< composite only
    bool motion_vectors = true;            ///< write forward/backward channels when given
    bool layer_vectors = false;            ///< also in each layer part (with motion_vectors, when given)
    double fps = 24.0;                     ///< frames per second
    int frame = 1001;                      ///< frame number
    std::string colour_space = "ACEScg";   ///< OCIO name of the output space
    std::optional<std::array<float, 8>> chromaticities;  ///< red, green, blue, white (x, y)
    std::string software = "dyntex";
    /// Plate px per canvas px; a proxy (not 1) says so in the "dyntex:scale" float attribute.
    double scale = 1.0;
    /// Motion blur (none: a sharp plate). With one every part says so: OpenEXR's standard
    /// "expTime" (the exposure, s: angle / 360 / fps) and the PlateShutter attributes.
    std::optional<PlateShutter> shutter;
    /// The groups that composite as one picture, as JSON (written as the composite part's
    /// "dyntex:layerGroups" string attribute when not empty), so a compositor's script can
    /// rebuild the composite from the parts.
    std::string layer_groups_json;
    /// What made the plate (plate_render_key), written as the composite part's
    /// "dyntex:renderKey" string attribute when not empty: --skip-existing keeps a plate only
    /// when it is this render's.
    std::string render_key;
    /// SMPTE drop-frame time code (at 29.97 and 59.94 fps; other rates are counted non-drop).
    bool drop_frame = false;
    /// Frames added to the frame number for its time code: the time code of frame f counts
    /// f + timecode_offset frames of the day (parse_timecode() of the start frame's label, minus
    /// the start frame, puts an edit's time code on the plates).
    long long timecode_offset = 0;
    /// An ACES image container (SMPTE ST 2065-4), written by OpenEXR's AcesOutputFile: one
    /// scanline part of R, G, B, A half, uncompressed, ACES (AP0) chromaticities and
    /// acesImageContainerFlag 1. The composite must be in ACES2065-1; `half`, `compression`,
    /// `single_part`, the vectors and the chromaticities are then not read.
    bool aces_container = false;
    /// Extra string attributes in every part's header (the pipeline's: shot, version, owner);
    /// none may be one the writer sets itself (plate_attribute_problem()).
    std::map<std::string, std::string> metadata;
    /// Cryptomatte ID mattes (cryptomatte.hpp) in the composite part, from
    /// PlateFrameView::id_matte: this many ranks (0: none), under the type name
    /// `cryptomatte_type`, with `cryptomatte_names` (the names whose ids the pixels hold) as the
    /// manifest. Not in an ACES container.
    int cryptomatte_ranks = 0;
    std::string cryptomatte_type = kCryptomatteType;
    std::vector<std::string> cryptomatte_names;
};

/// The frame of the day a SMPTE time code label names at `fps` ("HH:MM:SS:FF"; with
/// `drop_frame` at 29.97 or 59.94, "HH:MM:SS;FF" or ':' and the labels drop-frame counting skips
/// are refused; above 30 fps FF counts frame pairs and names the first of its pair), as the
/// plates' timeCode counts them. Errors: a malformed label, a field out of range, a rate above
/// 60 fps (no time code).
Result<long long> parse_timecode(const std::string& label, double fps, bool drop_frame);

/// Why `name` cannot be an extra plate attribute ("" if it can): one dyntex or OpenEXR writes
/// itself (channels, chromaticities, timeCode, software, oiio:ColorSpace, dyntex:..., ...), or
/// not 1 to 31 characters of letters, digits, '_', ':' and '.' (not starting with a digit: short
/// names keep the file's version field 2, as an ACES container needs).
std::string plate_attribute_problem(const std::string& name);

/// 16 hex digits identifying a render's plates: XXH64 over the renderer's inputs
/// (render::input_key), the motion (render::motion_key), how frame numbers map to times (the
/// start frame; `wrap_frames` > 0 when frames wrap into one loop of that many), the OCIO
/// config (ColourConfig::cache_id: it converts the frames into the output space), and every
/// PlateOptions field that changes a plate's bytes but the frame number (`software` carries
/// dyntex's version, so a new build renders again).
std::string plate_render_key(std::uint64_t input_key, std::uint64_t motion_key, int start_frame, long wrap_frames,
                             const std::string& colour_config_id, const PlateOptions& options);

/// One layer's picture over its box of the canvas.
struct PlateLayerView {
    std::string name;
    int x = 0;  ///< px, canvas column of the image's left edge
    int y = 0;  ///< px, canvas row of its top edge
    const ImageRGBA* image = nullptr;  ///< premultiplied; may be 0x0 (an empty layer)
    /// The layer's own vectors over the same box, 2 floats (dx, dy) per pixel of `image`, image
    /// axes, px/frame (as PlateFrameView's); null or empty: none.
    const std::vector<float>* forward = nullptr;
    const std::vector<float>* backward = nullptr;
    /// How the composite took the layer ("multiply", "screen", "add"; "" or "normal": over). Any
    /// other than over is written as the part's "dyntex:blend" string attribute.
    std::string blend;
    /// The layer's PSD group path ("trees/leaves"; "" at the top), written as "dyntex:group".
    std::string group;
};

/// What one plate holds. Vectors: 2 floats (dx, dy) per canvas pixel in IMAGE axes (y down),
/// px/frame; the writer converts them to the forward.v/backward.v convention above.
struct PlateFrameView {
    /// Pixels of the composite beyond each canvas edge: the display window is the canvas,
    /// [0, width - 2 overscan) x [0, height - 2 overscan), and the data windows reach past it
    /// (the composite's starts at -overscan). Layer views' x, y count from the composite's
    /// top-left pixel, as render::LayerFrame's do.
    int overscan = 0;
    const ImageRGBA* composite = nullptr;  ///< full canvas, with the overscan
    const std::vector<float>* forward = nullptr;   ///< may be null or empty
    const std::vector<float>* backward = nullptr;
    std::vector<PlateLayerView> layers;
    /// With PlateOptions::cryptomatte_ranks R: 2 R floats (id, share) a pixel of the composite,
    /// as render::FrameImage::id_matte holds them.
    const std::vector<float>* id_matte = nullptr;
};

/// Part names a plate will have for these layer names (composite first), after sanitising.
std::vector<std::string> plate_part_names(const std::vector<std::string>& layer_names, bool single_part);

/// Writes one plate atomically (temporary name, then rename). Errors name the file and frame.
Status write_plate(const std::string& path, const PlateFrameView& frame, const PlateOptions& options);

/// What a complete plate of a render must have.
struct PlateExpectation {
    int width = 0, height = 0;             ///< display window
    int overscan = 0;                      ///< the composite's data window reaches this far past it
    std::vector<std::string> part_names;   ///< as plate_part_names gives them
    bool motion_vectors = true;
    bool layer_vectors = false;            ///< the layer parts have vector channels too
    std::optional<bool> half;              ///< colour channels half (true) or float (false); unset: either
    bool aces_container = false;           ///< an ACES container: acesImageContainerFlag 1, uncompressed
    int cryptomatte_ranks = 0;             ///< the composite part has this many ranks of ID mattes
    std::string cryptomatte_type = kCryptomatteType;
    bool read_pixels = true;               ///< decode every part (catches damaged chunks)
    /// Not empty: the plate's "dyntex:renderKey" must be this (else the error's `where` is
    /// "dyntex:renderKey": a plate of another render, not a damaged one).
    std::string render_key;
};

/// What a plate says about itself (inspect PLATE.exr): read from its headers, no pixels.
struct PlateInfo {
    struct Part {
        std::string name;                   ///< "" in a single-part file
        std::vector<std::string> channels;  ///< OpenEXR's order (sorted), each "name (half|float|uint)"
        std::array<int, 4> data_window{};   ///< x min, y min, x max, y max (inclusive)
        std::string layer, group, blend;    ///< dyntex:layer, dyntex:group, dyntex:blend ("" if absent)
    };
    std::vector<Part> parts;
    std::array<int, 4> display_window{};
    std::string compression, colour_space, software, render_key, timecode;  ///< timecode "HH:MM:SS:FF" ("" if none)
    std::optional<int> frame;               ///< dyntex:frame
    double fps = 0;                         ///< framesPerSecond (0 if absent)
    /// The blur's shutter, when the plate has one; exp_time: OpenEXR's expTime (0 if absent).
    std::optional<PlateShutter> shutter;
    double exp_time = 0;
    bool aces_container = false;
    /// Cryptomatte types in the first part: the type name, its ranks (channel sets x 2) and the
    /// manifest's names.
    struct IdMattes {
        std::string type;
        int ranks = 0;
        std::vector<std::string> names;
    };
    std::vector<IdMattes> id_mattes;
};
/// How far read_plate_info() reads: the headers; also that every part has all its chunks; also
/// that every channel of every part decodes (whatever the plate's layout).
enum class PlateRead { Headers, Chunks, Pixels };
/// Errors: not an OpenEXR file, or one OpenEXR cannot open; with `depth`, a part that lacks
/// chunks (where: the part) or does not decode.
Result<PlateInfo> read_plate_info(const std::string& path, PlateRead depth = PlateRead::Headers);

/// "Is this plate complete and valid" (for --skip-existing): it opens as OpenEXR, has the
/// expected parts, size and exactly the expected channels (of the expected colour type, when
/// given), every part's chunks are present and (with read_pixels) decode. An error says what is
/// wrong.
Status check_plate(const std::string& path, const PlateExpectation& expected);

/// Writes display-referred 8-bit straight RGBA (ColourConfig::to_display_rgba8) as a PNG,
/// atomically: the --preview quick look. A non-empty `key` (what made it: the plate's render key,
/// the display, view and burn-in) is kept in the PNG as its "dyntex:previewKey" text.
Status write_preview_png(const std::string& path, int width, int height, const std::vector<unsigned char>& rgba8,
                         const std::string& key = {});
/// The "dyntex:previewKey" a preview PNG was written with ("" when it has none or cannot be
/// read): a kept plate's preview is made again when it is not this render's.
std::string preview_png_key(const std::string& path);

/// Draws `text` (one line, e.g. "bamboo 1001") into the bottom-left corner of a preview's 8-bit
/// straight RGBA, white outlined in black, at a height of max(12, height / 28) px, in DejaVu Sans
/// (OpenImageIO's render_text; Debian's fonts-dejavu-core): the burn-in a reviewer reads the
/// frame from. The plates never carry it. Errors: no such font.
Status burn_in_text(std::vector<unsigned char>& rgba8, int width, int height, const std::string& text);

/// How a preview GIF plays a sequence: every `every`-th frame, each shown `delay_cs` 1/100 s.
struct GifTiming {
    int every = 1;
    int delay_cs = 4;
    long frames = 0;  ///< frames in the GIF
};
/// GIF counts in 1/100 s, and browsers show a frame of under 2/100 s for 1/10 s (a delay of 0
/// makes a GIF that does not even loop): up to 50 fps every frame is kept, each shown
/// round(100 / fps) 1/100 s (24 fps plays at 25, 1 fps at 1); faster sequences keep one frame
/// in k, the fewest that last at least 2/100 s (60 fps: one in 2, at 33 a second; 240 fps: one
/// in 5, at 50). The delay field holds at most 65535.
GifTiming preview_gif_timing(double fps);
/// The previews `pngs` (in order; each as write_preview_png wrote it) as one looping animated
/// GIF at `fps` (preview_gif_timing(); with `timing`, what it chose), scaled down to at most
/// `max_width` px wide, over black where they are transparent (GIF has no partial alpha), written
/// atomically. OpenImageIO's GIF writer makes the palette (256 colours, dithered).
Status write_preview_gif(const std::string& path, const std::vector<std::string>& pngs, double fps, int max_width,
                         GifTiming* timing = nullptr);

/// A plate's composite (its first part's R, G, B, A) over its display window, premultiplied, in
/// the plate's space: what a kept plate's preview is made from.
Result<ImageRGBA> read_plate_composite(const std::string& path);

/// Expands a frame pattern: "####" (run of #, zero-padded to its length) or printf "%04d" / "%d";
/// the last such token is the frame's (see find_frame_token). A pattern with neither is taken as
/// with_frame_token() gives it.
std::string expand_frame_pattern(const std::string& pattern, int frame);
/// The pattern itself if it has a frame token, else with ".####" inserted before its extension
/// ("plates/shot.exr" -> "plates/shot.####.exr"): the files a render writes, to name in messages.
std::string with_frame_token(const std::string& pattern);
/// The frame token of a pattern, [start, end): its last run of '#' or "%<digits>d". False if none.
bool find_frame_token(const std::string& pattern, std::size_t& start, std::size_t& end);

/// How a blur is said to users, e.g. "180 degree shutter (centred on the frame), 8 samples"
/// (inspect's and check's words for a plate's or a shot's shutter).
std::string shutter_phrase(double angle_deg, double offset, int samples);

}  // namespace dyntex
