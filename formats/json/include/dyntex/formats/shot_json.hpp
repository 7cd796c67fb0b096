#pragma once
// Shot and rig files: load (validated against schemas/shot.schema.json and rig.schema.json) and
// write. Every error names the file, the JSON pointer and the problem.
#include <string>

#include <nlohmann/json.hpp>

#include "dyntex/core/shot.hpp"
#include "dyntex/core/status.hpp"

namespace dyntex {

/// One value of a shot file changed from the command line (`--set /wind/seed=2`), for wedges
/// and farm variants without a copy of the shot: the JSON value at `pointer` (RFC 6901) is
/// replaced, or added with any objects on its way, before the shot is validated, so it means
/// what it would mean in the file (a path is relative to the shot's folder). Under /rig, when
/// the shot names a rig file, it changes that file's values (/rig/groups/0/A0). An array's item
/// may also be named by its "name" (/rig/groups/leaf/A0).
struct ShotOverride {
    std::string pointer;   ///< "/wind/seed"
    nlohmann::json value;  ///< the text after '=' as JSON ("2", "true", "[1, 2]"), else that text as a string
    std::string text;      ///< "/wind/seed=2", as given
};

/// Reads "POINTER=VALUE"; a usage error (exit 2) at `option` when it is not one.
Result<ShotOverride> parse_shot_override(const std::string& text, const std::string& option = "--set");

/// Loads a *.shot.json: applies `overrides` in order, validates it, resolves its paths against
/// its folder, loads its rig (inline or a *.rig.json it names) and checks that the files it
/// names exist. An error at or under an overridden value says which --set made it, and is a
/// usage error (exit 2).
Result<ShotData> load_shot(const std::string& path, const std::vector<ShotOverride>& overrides = {});

/// Loads and validates a *.rig.json on its own.
Result<RigData> load_rig(const std::string& path);

/// Rig <-> JSON (the rig.schema.json form). `where` prefixes JSON pointers in errors.
Result<RigData> rig_from_json(const nlohmann::json& j, const std::string& file, const std::string& where);
nlohmann::json rig_to_json(const RigData& rig);

/// Writes a rig file atomically.
Status write_rig(const std::string& path, const RigData& rig);

/// Validates a document against schemas/<schema_name>.schema.json. The error names `file`, the
/// JSON pointer of the first bad value and what is wrong with it.
Status validate_against_schema(const nlohmann::json& doc, const std::string& schema_name, const std::string& file);

/// Parses a JSON file; a syntax error names the file, line and column.
Result<nlohmann::json> read_json_file(const std::string& path);
/// The error read_json_file() gives a path that is a folder or is not there; ok otherwise.
Status check_file_to_read(const std::string& path);

/// Whether `name` can be a shot's name (shot.schema.json's /name): letters, digits, '_', '.' and
/// '-', not empty and not starting with '.' or '-'. It names outputs and their folder, so ".."
/// would leave outputs.directory, ".x" would hide them and "-x" reads as an option in a shell.
bool is_shot_name(const std::string& name);
/// `stem` made a shot name: leading '.' and '-' dropped, every other character '_' ("my shot" ->
/// "my_shot", ".x" -> "x"); "" when nothing is left ("", "..").
std::string shot_name_from(const std::string& stem);

/// Expands "{name}" in an output pattern from the shot.
std::string expand_output_name(const std::string& pattern, const ShotData& shot);

/// The choice nearest `word` by edit distance if it is within `max_distance` edits (for "did you
/// mean"), else "".
std::string closest_match(const std::string& word, const std::vector<std::string>& choices, std::size_t max_distance = 2);

}  // namespace dyntex
