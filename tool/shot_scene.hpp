#pragma once
// What render, export and run all start from: a shot with its colour config, its layer stack
// (premultiplied, in the working space) and its card meshes.
#include <string>

#include <nlohmann/json.hpp>

#include "dyntex/core/card_mesh.hpp"
#include "dyntex/core/image.hpp"
#include "dyntex/core/motion.hpp"
#include "dyntex/core/shot.hpp"
#include "dyntex/core/status.hpp"
#include "dyntex/formats/colour.hpp"
#include "dyntex/rig/regions.hpp"

namespace dyntex::tool {

struct GlobalOptions;

struct ShotScene {
    ShotData shot;
    ColourConfig colour;
    LayerStack stack;
    CardSet cards;
    std::vector<std::string> rig_notes;  ///< rig_fit_note(), for the rig file (rig_file())
};

struct GlobalOptions;
/// The notes a loaded scene has for its reader: what the layer reader skipped or approximated
/// (on the layers file) and whether the rig follows the painting (on the rig file).
void scene_notes(const GlobalOptions& g, const ShotScene& scene);

/// The file the shot's rig came from: its rig file, or the shot when the rig is inline.
std::string rig_file(const ShotData& shot);

/// The shot's own motion file: outputs.motion under outputs.directory, where bake and run write it.
std::string shot_motion_path(const ShotData& shot);
/// Whether that file is there (the shot is baked).
bool shot_motion_baked(const ShotData& shot);
/// The shot's own plates: the outputs.plates pattern under outputs.directory, where render writes
/// them by default.
std::string shot_plates_path(const ShotData& shot);
/// The motion file a command reads: `given` (--motion), else the shot's own when it is there
/// (an information line says which), else a usage error at --motion saying how to make it.
Result<std::string> motion_to_read(const std::string& given, const ShotData& shot, const GlobalOptions& g);
/// The same from the shot's file (read with g.set only when `given` is empty; a `given` that is
/// not a file is its error): before the layers and cards are loaded, so a missing motion file is
/// said at once.
Result<std::string> motion_to_read(const std::string& given, const std::string& shot_path, const GlobalOptions& g);

/// A note when the rig does not follow the painting: of the paint of the rigged layers, under a
/// quarter lies in their bones' regions (method.md 5: a1..a6 or rects; a rig drawn on its painting
/// has 80-100 % there, the rest goes to the nearest bone), as when the painting was resized or
/// its layers moved after rigging: every pixel then moves with a bone that is not under it. Says
/// how many nodes lie off the canvas too. `regions`: compute_regions' report. Empty when it fits.
std::string rig_fit_note(const ShotData& shot, const LayerStack& stack, const std::vector<LayerRegionReport>& regions);

/// The rig fits the layers: every layer its bones name is in the stack (the error names the rig
/// file and layer), and every node lies within the canvas's size of the canvas (the error names
/// the node's JSON pointer).
Status check_rig_fits_layers(const ShotData& shot, const LayerStack& stack);

/// The shot's working and output colour spaces are in the config (the shot's error at
/// /colour/working_space or /colour/output_space, not the painting's).
Status check_shot_spaces(const ShotData& shot, const ColourConfig& cc);

/// The previews' display and view are in the config and OCIO can apply them to the output space
/// (ColourConfig::check_display_view): the shot's error at /colour/display or /colour/view.
Status check_shot_previews(const ShotData& shot, const ColourConfig& cc);

/// Loads the shot, its OCIO config (`ocio_override`, else the shot's colour.ocio_config, else
/// $OCIO, else dyntex's own), checks that the working and output spaces exist in it, reads the
/// layer stack, checks that every layer the rig names is in it, and builds the card meshes.
/// The shot is read with the command line's --set changes (g.set).
Result<ShotScene> load_shot_scene(const GlobalOptions& g, const std::string& shot_path, const std::string& ocio_override = "");

/// Reads a motion file (read_motion) and checks that it drives this rig (motion_fits_rig): a
/// motion baked for another shot, or before the rig changed, is an error naming the motion file.
Result<Motion> load_motion_for(const std::string& motion_path, const RigData& rig);

/// A note when a plant motion's loop is not the shot's (the shot's loop was edited after the
/// bake): the plates and exports follow the motion's; empty when they agree.
std::string motion_loop_note(const Motion& motion, const ShotData& shot, const std::string& motion_path);

/// The layer groups that composite as one picture (LayerGroup: faded, or isolated with a mode),
/// as `inspect --json` lists them and the plates' composite part carries them
/// ("dyntex:layerGroups"): [{name, opacity, blend ("pass through" or the mode), layers}].
nlohmann::ordered_json layer_groups_json(const LayerStack& stack);

}  // namespace dyntex::tool
