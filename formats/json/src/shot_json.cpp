// Shot and rig files: parse, validate against schemas/, resolve paths, fill ShotData / RigData.
#include "dyntex/formats/shot_json.hpp"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <regex>
#include <sstream>
#include <string_view>

#include <valijson/adapters/nlohmann_json_adapter.hpp>
#include <valijson/schema.hpp>
#include <valijson/schema_parser.hpp>
#include <valijson/validation_results.hpp>
#include <valijson/validator.hpp>

#include "dyntex/formats/atomic_file.hpp"
#include "dyntex/formats/walk_json.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace dyntex {

namespace {

std::string pointer_escape(const std::string& key) {
    std::string out;
    for (char c : key) {
        if (c == '~') out += "~0";
        else if (c == '/') out += "~1";
        else out += c;
    }
    return out;
}

// Levenshtein distance, for "did you mean" on misspelt keys.
std::size_t edit_distance(const std::string& a, const std::string& b) {
    std::vector<std::size_t> row(b.size() + 1);
    for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
    for (std::size_t i = 1; i <= a.size(); ++i) {
        std::size_t prev = row[0];
        row[0] = i;
        for (std::size_t j = 1; j <= b.size(); ++j) {
            const std::size_t cur = row[j];
            row[j] = std::min({row[j] + 1, row[j - 1] + 1, prev + (a[i - 1] == b[j - 1] ? 0 : 1)});
            prev = cur;
        }
    }
    return row[b.size()];
}

const json* resolve_ref(const json& root, const json& node) {
    if (!node.contains("$ref")) return &node;
    const std::string ref = node["$ref"].get<std::string>();
    if (ref.rfind("#/", 0) != 0) return &node;
    try {
        return &root.at(json::json_pointer(ref.substr(1)));
    } catch (const json::exception&) {
        return &node;
    }
}

// Unknown keys first, with a suggestion: valijson's message for additionalProperties names
// neither the key's pointer nor what was meant.
std::optional<Error> find_unknown_key(const json& schema_root, const json& schema, const json& doc,
                                      const std::string& pointer, const std::string& file) {
    const json* s = resolve_ref(schema_root, schema);
    if (doc.is_object() && s->contains("properties")) {
        const json& props = (*s)["properties"];
        const bool closed = s->contains("additionalProperties") && (*s)["additionalProperties"] == false;
        for (const auto& [key, value] : doc.items()) {
            if (props.contains(key)) {
                if (auto e = find_unknown_key(schema_root, props[key], value, pointer + "/" + pointer_escape(key), file)) return e;
            } else if (closed) {
                std::vector<std::string> known_keys;
                for (const auto& [known, unused] : props.items()) { (void)unused; known_keys.push_back(known); }
                const std::string best = closest_match(key, known_keys);
                std::string msg = "unknown key '" + key + "'";
                if (!best.empty()) msg += " (did you mean '" + best + "'?)";
                else {
                    msg += "; allowed here:";
                    for (const auto& [known, unused] : props.items()) { (void)unused; msg += " " + known; }
                }
                return Error{file, pointer + "/" + pointer_escape(key), msg};
            }
        }
    }
    if (doc.is_array() && s->contains("items") && (*s)["items"].is_object()) {
        for (std::size_t i = 0; i < doc.size(); ++i)
            if (auto e = find_unknown_key(schema_root, (*s)["items"], doc[i], pointer + "/" + std::to_string(i), file)) return e;
    }
    return std::nullopt;
}

struct LoadedSchema {
    json doc;
    std::unique_ptr<valijson::Schema> schema;
};

Result<const LoadedSchema*> get_schema(const std::string& name) {
    static std::mutex mutex;
    static std::map<std::string, std::unique_ptr<LoadedSchema>> cache;
    std::lock_guard lock(mutex);
    if (auto it = cache.find(name); it != cache.end()) return it->second.get();
    const std::string path = std::string(DYNTEX_SCHEMA_DIR) + "/" + name + ".schema.json";
    std::ifstream in(path);
    if (!in) return Error{path, "", "dyntex's schema file is missing (broken installation)"};
    auto loaded = std::make_unique<LoadedSchema>();
    try {
        loaded->doc = json::parse(in);
        loaded->schema = std::make_unique<valijson::Schema>();
        valijson::SchemaParser parser;
        valijson::adapters::NlohmannJsonAdapter adapter(loaded->doc);
        parser.populateSchema(adapter, *loaded->schema);
    } catch (const std::exception& e) {
        return Error{path, "", std::string("dyntex's schema cannot be parsed: ") + e.what()};
    }
    const LoadedSchema* out = loaded.get();
    cache[name] = std::move(loaded);
    return out;
}

// valijson context "<root>", "[wind]", "[0]" -> JSON pointer "/wind/0".
std::string context_to_pointer(const std::vector<std::string>& context) {
    std::string out;
    for (const std::string& part : context) {
        if (part == "<root>") continue;
        std::string key = part;
        if (key.size() >= 2 && key.front() == '[' && key.back() == ']') key = key.substr(1, key.size() - 2);
        if (key.size() >= 2 && key.front() == '"' && key.back() == '"') key = key.substr(1, key.size() - 2);
        out += "/" + pointer_escape(key);
    }
    return out;
}

std::string describe_value(const json& v) {
    std::string s = v.dump();
    if (s.size() > 40) s = s.substr(0, 37) + "...";
    return s;
}

std::string type_name(const json& v) {
    if (v.is_number_integer()) return "integer";
    if (v.is_number()) return "number";
    return v.type_name();
}

// The schema node that describes the value at `pointer` (through properties, items and local
// $refs), or null.
const json* schema_node_at(const json& root, const std::string& pointer) {
    const json* node = resolve_ref(root, root);
    std::stringstream ss(pointer);
    std::string part;
    std::getline(ss, part, '/');  // before the first '/'
    while (std::getline(ss, part, '/')) {
        if (node->contains("properties") && (*node)["properties"].contains(part)) node = &(*node)["properties"][part];
        else if (node->contains("items") && (*node)["items"].is_object()) node = &(*node)["items"];
        else return nullptr;
        node = resolve_ref(root, *node);
    }
    return node;
}

// What one of dyntex's own documents is, by its "schema" (for a file given where another kind
// is expected: a motion file as the shot, say).
const char* document_kind(const std::string& schema) {
    if (schema == "dyntex.shot") return "a shot";
    if (schema == "dyntex.motion") return "a motion file";
    if (schema == "dyntex.rig") return "a rig file";
    if (schema == "dyntex.layers") return "a layers manifest";
    return nullptr;
}

}  // namespace

Status validate_against_schema(const json& doc, const std::string& schema_name, const std::string& file) {
    // Another of dyntex's documents in this one's place: say what it is, not which of its keys
    // this schema does not know.
    if (doc.is_object() && doc.contains("schema") && doc["schema"].is_string()) {
        const std::string given = doc["schema"].get<std::string>();
        const char* is = document_kind(given);
        const char* wanted = document_kind("dyntex." + schema_name);
        if (is && wanted && given != "dyntex." + schema_name)
            return Error{file, "/schema", std::string("this is ") + is + " (\"" + given + "\"), where " + wanted + " is expected"};
    }
    auto schema = get_schema(schema_name);
    if (!schema) return schema.error();
    if (auto e = find_unknown_key((*schema)->doc, (*schema)->doc, doc, "", file)) return *e;

    valijson::Validator validator;
    valijson::ValidationResults results;
    valijson::adapters::NlohmannJsonAdapter target(doc);
    if (validator.validate(*(*schema)->schema, target, &results)) return {};

    // Report the most specific problem: the error with the deepest context.
    valijson::ValidationResults::Error err, best;
    std::size_t best_depth = 0;
    bool have = false;
    while (results.popError(err)) {
        if (!have || err.context.size() > best_depth) {
            best = err;
            best_depth = err.context.size();
            have = true;
        }
    }
    const std::string pointer = context_to_pointer(best.context);
    // valijson prints its bounds with six decimals ("greater than 0.200000"): trim the zeros.
    std::string msg = std::regex_replace(best.description, std::regex(R"((\d)\.(\d*?)0+\b)"), "$1.$2");
    msg = std::regex_replace(msg, std::regex(R"((\d)\.(\s|\)|$))"), "$1$2");
    // valijson says only that a regex failed: say what the field is for instead.
    if (msg.find("'pattern'") != std::string::npos)
        if (const json* node = schema_node_at((*schema)->doc, pointer); node && node->contains("description"))
            msg = "not of the form this field takes: " + (*node)["description"].get<std::string>();
    // ... or that a key matched no pattern of an object of free names (outputs.metadata).
    std::smatch key;
    if (std::regex_search(msg, key, std::regex(R"(could not be validated using .* constraints: '(.*)'\.$)")))
        if (const json* node = schema_node_at((*schema)->doc, pointer); node && node->contains("description"))
            msg = "the name '" + key[1].str() + "' is not one this field takes: " + (*node)["description"].get<std::string>();
    try {
        const json& bad = doc.at(json::json_pointer(pointer));
        msg += " (found " + type_name(bad) + " " + describe_value(bad) + ")";
    } catch (const json::exception&) {
    }
    return Error{file, pointer.empty() ? "/" : pointer, msg};
}

Status check_file_to_read(const std::string& path) {
    std::error_code ec;
    // A folder opens as a stream on Linux and reads as an empty file ("unexpected end of input").
    if (fs::is_directory(path, ec)) return Error{path, "", "is a folder, not a file"};
    if (!fs::exists(path, ec)) return Error{path, "", "file not found"};
    return {};
}

Result<json> read_json_file(const std::string& path) {
    if (Status st = check_file_to_read(path); !st) return st.error();
    std::ifstream in(path, std::ios::binary);
    if (!in) return Error{path, "", "cannot be read"};  // there (check_file_to_read), but not for us
    std::stringstream buffer;
    buffer << in.rdbuf();
    const std::string text = buffer.str();
    try {
        return json::parse(text);
    } catch (const json::parse_error& e) {
        // A file of another kind given for a JSON one: say what it is (by its first bytes).
        struct Kind { std::string_view magic; const char* what; const char* hint; };
        static const Kind kKinds[] = {
            {"8BPS", "a Photoshop document", ": dyntex init PAINTING.psd -o X.shot.json makes a shot of it"},
            {"DTXQ", "a motion file's packed coefficients", ": give the .motion.json beside it"},
            {"\x76\x2f\x31\x01", "an OpenEXR image", ""},
            {"\x89PNG", "a PNG image", ""},
            {"glTF", "a binary glTF", ""},
            {"#usda", "a USD layer", ""},
            {"PK\x03\x04", "a zip archive", ""}};
        for (const Kind& k : kKinds)
            if (text.compare(0, k.magic.size(), k.magic) == 0)
                return Error{path, "", std::string("is ") + k.what + ", not a JSON file" + k.hint};
        // Byte offset -> line and column.
        std::size_t line = 1, col = 1;
        for (std::size_t i = 0; i < std::min<std::size_t>(e.byte, text.size()) && i + 1 < e.byte; ++i) {
            if (text[i] == '\n') { ++line; col = 1; } else ++col;
        }
        return Error{path, "line " + std::to_string(line) + ", column " + std::to_string(col),
                     "not valid JSON: " + std::string(e.what())};
    }
}

Result<RigData> rig_from_json(const json& j, const std::string& file, const std::string& where) {
    RigData rig;
    if (j.contains("groups")) {
        for (std::size_t i = 0; i < j["groups"].size(); ++i) {
            const json& g = j["groups"][i];
            PlantGroup group;
            group.name = g.at("name").get<std::string>();
            for (const PlantGroup& other : rig.groups)
                if (other.name == group.name)
                    return Error{file, where + "/groups/" + std::to_string(i) + "/name", "group '" + group.name + "' is defined twice"};
            group.f0_hz = g.value("f0", group.f0_hz);
            group.tau0_s = g.value("tau0", group.tau0_s);
            group.A0 = g.value("A0", group.A0);
            group.modes = g.value("modes", group.modes);
            group.thickness_from_image = g.value("thickness_from_image", false);
            rig.groups.push_back(group);
        }
    }
    if (rig.groups.empty()) {
        PlantGroup fallback;
        fallback.name = "default";
        rig.groups.push_back(fallback);
    }

    for (const json& n : j.at("nodes")) {
        Node node;
        node.name = n.value("name", "");
        node.pos = {n["pos"][0].get<double>(), n["pos"][1].get<double>()};
        node.fixed = n.value("fixed", false);
        rig.nodes.push_back(node);
    }
    const json& bones = j.at("bones");
    for (std::size_t i = 0; i < bones.size(); ++i) {
        const json& b = bones[i];
        const std::string at = where + "/bones/" + std::to_string(i);
        Bone bone;
        bone.name = b.value("name", "bone" + std::to_string(i));
        bone.from = b["from"].get<int>();
        bone.to = b["to"].get<int>();
        for (const char* key : {"from", "to"}) {
            const int idx = b[key].get<int>();
            if (idx >= static_cast<int>(rig.nodes.size()))
                return Error{file, at + "/" + key, "node index " + std::to_string(idx) + " is out of range (the rig has " +
                                                       std::to_string(rig.nodes.size()) + " nodes)"};
        }
        if (b.contains("group")) {
            const std::string name = b["group"].get<std::string>();
            auto it = std::find_if(rig.groups.begin(), rig.groups.end(), [&](const PlantGroup& g) { return g.name == name; });
            if (it == rig.groups.end()) return Error{file, at + "/group", "no group named '" + name + "' in /groups"};
            bone.group = static_cast<int>(it - rig.groups.begin());
        }
        const std::string layer = b.value("layer", "");
        auto it = std::find(rig.layer_names.begin(), rig.layer_names.end(), layer);
        if (it == rig.layer_names.end()) {
            rig.layer_names.push_back(layer);
            it = rig.layer_names.end() - 1;
        }
        bone.layer = static_cast<int>(it - rig.layer_names.begin());
        if (b.contains("rect")) {
            RectRegion r;
            r.half_width_px = b["rect"].value("half_width", r.half_width_px);
            r.extend_start_px = b["rect"].value("extend_start", r.extend_start_px);
            r.extend_end_px = b["rect"].value("extend_end", r.extend_end_px);
            bone.rect = r;
        }
        rig.bones.push_back(bone);
    }
    if (const std::string problem = build_topology(rig); !problem.empty()) return Error{file, where + "/bones", problem};
    if (j.contains("groups")) {
        for (std::size_t i = 0; i < j["groups"].size(); ++i) {
            const json& g = j["groups"][i];
            if (!g.contains("representative")) continue;
            const std::string name = g["representative"].get<std::string>();
            auto it = std::find_if(rig.bones.begin(), rig.bones.end(), [&](const Bone& b) { return b.name == name; });
            if (it == rig.bones.end())
                return Error{file, where + "/groups/" + std::to_string(i) + "/representative", "no bone named '" + name + "'"};
            rig.groups[i].representative_bone = static_cast<int>(it - rig.bones.begin());
        }
    }
    return rig;
}

json rig_to_json(const RigData& rig) {
    json j = json::object();
    j["schema"] = "dyntex.rig";
    j["version"] = 1;
    json nodes = json::array();
    for (const Node& n : rig.nodes) {
        json node = {{"name", n.name}, {"pos", {n.pos.x, n.pos.y}}};
        if (n.fixed) node["fixed"] = true;
        nodes.push_back(node);
    }
    j["nodes"] = nodes;
    json bones = json::array();
    for (const Bone& b : rig.bones) {
        json bone = {{"name", b.name}, {"from", b.from}, {"to", b.to}};
        if (b.group >= 0 && b.group < static_cast<int>(rig.groups.size())) bone["group"] = rig.groups[b.group].name;
        if (b.layer >= 0 && b.layer < static_cast<int>(rig.layer_names.size())) bone["layer"] = rig.layer_names[b.layer];
        if (b.rect)
            bone["rect"] = {{"half_width", b.rect->half_width_px}, {"extend_start", b.rect->extend_start_px}, {"extend_end", b.rect->extend_end_px}};
        bones.push_back(bone);
    }
    j["bones"] = bones;
    json groups = json::array();
    for (const PlantGroup& g : rig.groups) {
        json group = {{"name", g.name}, {"f0", g.f0_hz}, {"tau0", g.tau0_s}, {"A0", g.A0}, {"modes", g.modes}};
        if (g.thickness_from_image) group["thickness_from_image"] = true;
        if (g.representative_bone && *g.representative_bone < static_cast<int>(rig.bones.size()))
            group["representative"] = rig.bones[*g.representative_bone].name;
        groups.push_back(group);
    }
    j["groups"] = groups;
    return j;
}

Status write_rig(const std::string& path, const RigData& rig) { return write_file_atomic(path, rig_to_json(rig).dump(1) + "\n"); }

namespace {

Status require_file(const std::string& shot_file, const std::string& pointer, const std::string& path) {
    std::error_code ec;
    if (!fs::exists(path, ec)) return Error{shot_file, pointer, "file not found: " + path};
    if (!fs::is_regular_file(path, ec)) return Error{shot_file, pointer, "not a regular file: " + path};
    return {};
}

Status parse_wind(const json& w, WindParams& out) {
    const std::string type = w.value("type", "stochastic");
    out.kind = type == "harmonic" ? WindKind::Harmonic : type == "none" ? WindKind::None : WindKind::Stochastic;
    out.mean_speed = w.value("mean_speed", out.mean_speed);
    out.direction_deg = w.value("direction", out.direction_deg);
    out.air_density = w.value("air_density", out.air_density);
    out.turbulence_intensity = w.value("turbulence", out.turbulence_intensity);
    if (w.contains("spectrum")) {
        const json& s = w["spectrum"];
        out.spectrum = s.value("type", "kaimal") == "band" ? WindSpectrum::BandLimited : WindSpectrum::Kaimal;
        out.cutoff_hz = s.value("cutoff_hz", out.cutoff_hz);
        out.max_frequency_hz = s.value("max_hz", out.max_frequency_hz);
        out.band_low_hz = s.value("low_hz", out.band_low_hz);
        out.band_high_hz = s.value("high_hz", out.band_high_hz);
    }
    out.correlation_length = w.value("correlation_length", out.correlation_length);
    out.direction_spread_deg = w.value("direction_spread", out.direction_spread_deg);
    out.seed = w.value("seed", out.seed);
    out.travel_speed = w.value("travel_speed", out.travel_speed);
    if (w.contains("harmonics"))
        for (const json& h : w["harmonics"])
            out.harmonics.push_back({h["k"].get<int>(), h["amplitude"].get<double>(), h.value("phase", 0.0),
                                     h.value("direction", out.direction_deg)});
    return {};
}

}  // namespace

std::string closest_match(const std::string& word, const std::vector<std::string>& choices, std::size_t max_distance) {
    std::string best;
    std::size_t best_d = max_distance + 1;
    for (const std::string& c : choices)
        if (const std::size_t d = edit_distance(word, c); d < best_d) { best_d = d; best = c; }
    return best;
}

namespace {
bool shot_name_char(char c) {
    return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' || c == '.' || c == '-';
}
}  // namespace

bool is_shot_name(const std::string& name) {
    return !name.empty() && name[0] != '.' && name[0] != '-' && std::all_of(name.begin(), name.end(), shot_name_char);
}

std::string shot_name_from(const std::string& stem) {
    // Leading dots and dashes dropped; then byte by byte, so a UTF-8 character of several bytes
    // becomes one '_' a byte.
    const std::size_t first = std::min(stem.find_first_not_of(".-"), stem.size());
    std::string out;
    for (char c : stem.substr(first)) out += shot_name_char(c) ? c : '_';
    return out;
}

std::string expand_output_name(const std::string& pattern, const ShotData& shot) {
    std::string out = pattern;
    for (std::size_t pos; (pos = out.find("{name}")) != std::string::npos;) out.replace(pos, 6, shot.name);
    return out;
}

Result<ShotOverride> parse_shot_override(const std::string& text, const std::string& option) {
    const std::size_t eq = text.find('=');
    const std::string form = "takes POINTER=VALUE, a JSON pointer into the shot and its new value (/wind/seed=2)";
    if (eq == std::string::npos) return Error{"", option, "'" + text + "' has no '=': " + form, 2};
    ShotOverride o;
    o.text = text;
    o.pointer = text.substr(0, eq);
    if (o.pointer.empty() || o.pointer[0] != '/')
        return Error{"", option, "'" + text + "': '" + o.pointer + "' is not a JSON pointer (it starts with '/'): " + form, 2};
    try {
        (void)json::json_pointer(o.pointer);
    } catch (const json::exception&) {
        return Error{"", option, "'" + text + "': '" + o.pointer + "' is not a JSON pointer ('~' is written ~0, '/' in a name ~1)", 2};
    }
    const std::string value = text.substr(eq + 1);
    // JSON when it parses as JSON, else the text itself: /name=sh020 and /name="sh020" are alike.
    o.value = json::parse(value, nullptr, false);
    if (o.value.is_discarded()) o.value = value;
    return o;
}

namespace {

// One --set as it applies to one file: its pointer in that file (under /rig for a rig file the
// shot names, without the /rig), array items named by index.
struct FileSet {
    std::string pointer;
    const ShotOverride* set;
};

// Splits an RFC 6901 pointer into its unescaped tokens, and back.
std::vector<std::string> pointer_tokens(const std::string& pointer) {
    std::vector<std::string> out;
    for (json::json_pointer p(pointer); !p.empty(); p = p.parent_pointer()) out.insert(out.begin(), p.back());
    return out;
}
std::string pointer_of(const std::vector<std::string>& tokens) {
    std::string out;
    for (const std::string& t : tokens) out += "/" + pointer_escape(t);
    return out;
}

// Applies one --set to a document: the value at `pointer`, replaced or added with any objects on
// its way. An array's item may be named by its "name" (/rig/groups/leaf/A0), as `inspect` lists
// them; `applied` is the pointer with such names as indices.
Status apply_set(json& doc, const std::string& pointer, const ShotOverride& o, const std::string& file, std::string& applied) {
    std::vector<std::string> tokens = pointer_tokens(pointer);
    const json* node = &doc;
    std::vector<std::string> on_way;  // the tokens walked so far
    for (std::string& t : tokens) {
        const std::string here = on_way.empty() ? "/" : pointer_of(on_way);
        if (node->is_array()) {
            const bool index = t == "-" || (!t.empty() && t.find_first_not_of("0123456789") == std::string::npos &&
                                            (t.size() == 1 || t[0] != '0'));
            if (!index) {
                std::vector<std::string> names;
                std::size_t found = node->size();
                for (std::size_t i = 0; i < node->size(); ++i)
                    if (const json& item = (*node)[i]; item.is_object() && item.contains("name") && item["name"].is_string()) {
                        names.push_back(item["name"].get<std::string>());
                        if (names.back() == t && found == node->size()) found = i;
                    }
                if (found == node->size()) {
                    const std::string near = closest_match(t, names);
                    std::string list;
                    for (std::size_t i = 0; i < names.size() && i < 12; ++i) list += (i ? ", " : "") + names[i];
                    if (names.size() > 12) list += ", ...";
                    return Error{file, here,
                                 "is an array, and --set " + o.text + " names an item '" + t + "' it does not have" +
                                     (near.empty() ? "" : " (did you mean '" + near + "'?)") + " (" +
                                     (names.empty() ? "its items are named by index, from 0"
                                                    : "items are named by index, from 0, or by name: " + list) +
                                     ")",
                                 2};
                }
                t = std::to_string(found);
            }
        } else if (!node->is_object()) {
            return Error{file, here,
                         std::string(node->is_number_integer() ? "is an " : "is a ") + type_name(*node) + ", so --set " +
                             o.text + " cannot set a value inside it",
                         2};
        }
        on_way.push_back(t);
        if (&t == &tokens.back()) break;
        const json::json_pointer next(pointer_of(on_way));
        if (!doc.contains(next)) break;  // objects from here on are added
        node = &doc.at(next);
    }
    applied = pointer_of(tokens);
    try {
        doc[json::json_pointer(applied)] = o.value;
    } catch (const json::exception& e) {
        return Error{file, pointer_of(on_way), "--set " + o.text + " cannot be applied: " + e.what(), 2};
    }
    return {};
}

// True when pointer `at` is `p` or lies under it.
bool at_or_under(const std::string& at, const std::string& p) {
    return at == p || (at.size() > p.size() && at.compare(0, p.size(), p) == 0 && at[p.size()] == '/');
}

// A problem with a value the command line set (or with an object it added on the way to one: a
// misspelt key) is the command line's: a usage error naming the last --set of it. `original` is
// the file's document before the sets.
Error blame_set(Error e, const std::vector<FileSet>& sets, const json& original, const std::string& file) {
    if (e.file != file) return e;
    auto added = [&](const std::string& where) {
        try {
            return !original.contains(json::json_pointer(where));
        } catch (const json::exception&) {
            return false;
        }
    };
    for (auto s = sets.rbegin(); s != sets.rend(); ++s)
        if (at_or_under(e.where, s->pointer) || (at_or_under(s->pointer, e.where) && added(e.where))) {
            e.message += " (as set by --set " + s->set->text + ")";
            e.exit_code = 2;
            break;
        }
    return e;
}

// load_rig() with the --set values under the shot's /rig applied to the rig file.
Result<RigData> load_rig_set(const std::string& path, const std::vector<const ShotOverride*>& sets) {
    auto doc = read_json_file(path);
    if (!doc) return doc.error();
    const json original = sets.empty() ? json() : *doc;
    std::vector<FileSet> applied;
    for (const ShotOverride* o : sets) {
        FileSet f{{}, o};
        if (Status st = apply_set(*doc, o->pointer.substr(4), *o, path, f.pointer); !st) return st.error();
        applied.push_back(f);
    }
    if (Status st = validate_against_schema(*doc, "rig", path); !st) return blame_set(st.error(), applied, original, path);
    Result<RigData> rig = rig_from_json(*doc, path, "");
    if (!rig) return blame_set(rig.error(), applied, original, path);
    return rig;
}

Result<ShotData> load_shot_doc(const std::string& path, json& doc, const std::vector<ShotOverride>& overrides,
                               const std::vector<const ShotOverride*>& rig_sets);

}  // namespace

Result<RigData> load_rig(const std::string& path) { return load_rig_set(path, {}); }

Result<ShotData> load_shot(const std::string& path, const std::vector<ShotOverride>& overrides) {
    auto doc = read_json_file(path);
    if (!doc) return doc.error();
    const json original = overrides.empty() ? json() : *doc;
    // In order; those under /rig while the shot names a rig file change that file's values.
    std::vector<FileSet> applied;
    std::vector<const ShotOverride*> rig_sets;
    for (const ShotOverride& o : overrides) {
        if (at_or_under(o.pointer, "/rig") && o.pointer != "/rig" && doc->contains("rig") && (*doc)["rig"].is_string()) {
            rig_sets.push_back(&o);
            continue;
        }
        FileSet f{{}, &o};
        if (Status st = apply_set(*doc, o.pointer, o, path, f.pointer); !st) return st.error();
        applied.push_back(f);
    }
    Result<ShotData> shot = load_shot_doc(path, *doc, overrides, rig_sets);
    if (!shot) return blame_set(shot.error(), applied, original, path);
    return shot;
}

namespace {

Result<ShotData> load_shot_doc(const std::string& path, json& doc_in, const std::vector<ShotOverride>& overrides,
                               const std::vector<const ShotOverride*>& rig_sets) {
    const json& doc = doc_in;
    if (Status s = validate_against_schema(doc, "shot", path); !s) return s.error();

    ShotData shot;
    shot.shot_file = path;
    for (const ShotOverride& o : overrides) shot.overrides.push_back(o.text);
    const fs::path dir = fs::absolute(fs::path(path)).parent_path();
    auto resolve = [&](const std::string& p) { return (dir / p).lexically_normal().string(); };
    std::string stem = fs::path(path).filename().string();
    if (auto pos = stem.find(".shot.json"); pos != std::string::npos) stem = stem.substr(0, pos);
    else stem = fs::path(path).stem().string();
    // Without "name", the file names the shot; a file name that cannot (a space, a leading
    // dot: see is_shot_name()) is refused with the name to add, rather than renamed unsaid.
    if (!doc.contains("name") && !is_shot_name(stem)) {
        const std::string fix = shot_name_from(stem);
        if (stem.empty()) return Error{path, "/name", "the shot has no name and its file name gives none: add a \"name\""};
        return Error{path, "/name",
                     "the shot has no name and its file name '" + stem + "' cannot be one (letters, digits, _ . and -, "
                     "not starting with . or -)" + (fix.empty() ? ": add a \"name\"" : ": add \"name\": \"" + fix + "\"")};
    }
    shot.name = doc.value("name", stem);

    const json& layers = doc["layers"];
    std::string layer_key;
    if (layers.contains("psd")) { shot.layer_source = LayerSource::Psd; layer_key = "psd"; }
    else if (layers.contains("manifest")) { shot.layer_source = LayerSource::Manifest; layer_key = "manifest"; }
    else { shot.layer_source = LayerSource::MultipartExr; layer_key = "exr"; }
    shot.layers_path = resolve(layers[layer_key].get<std::string>());
    if (Status s = require_file(path, "/layers/" + layer_key, shot.layers_path); !s) return s.error();
    shot.layer_colorspace = doc.value("layer_colorspace", shot.layer_colorspace);
    shot.layer_colorspace_set = doc.contains("layer_colorspace");

    if (doc.contains("background")) {
        const json& b = doc["background"];
        if (b.contains("key")) {
            shot.background.key = true;
            for (int c = 0; c < 3; ++c) shot.background.key_rgb[c] = b["key"][c].get<float>();
        }
        shot.background.tolerance = b.value("tolerance", shot.background.tolerance);
    }
    if (doc.contains("scale")) {
        shot.pixels_per_metre = doc["scale"].value("pixels_per_metre", shot.pixels_per_metre);
        shot.ground_y_px = doc["scale"].value("ground_y", shot.ground_y_px);
    }

    if (doc["rig"].is_string()) {
        shot.rig_path = resolve(doc["rig"].get<std::string>());
        if (Status s = require_file(path, "/rig", shot.rig_path); !s) return s.error();
        auto rig = load_rig_set(shot.rig_path, rig_sets);
        if (!rig) return rig.error();
        shot.rig = std::move(*rig);
    } else {
        if (Status s = validate_against_schema(doc["rig"], "rig", path); !s) {
            Error e = s.error();
            e.where = "/rig" + (e.where == "/" ? "" : e.where);
            return e;
        }
        auto rig = rig_from_json(doc["rig"], path, "/rig");
        if (!rig) return rig.error();
        shot.rig = std::move(*rig);
    }

    const std::string dyn = doc.value("dynamics", "plant");
    shot.dynamics = dyn == "walk" ? Dynamics::Walk : dyn == "rest" ? Dynamics::Rest : Dynamics::Plant;
    if (doc.contains("wind"))
        if (Status s = parse_wind(doc["wind"], shot.wind); !s) return s.error();
    if (doc.contains("walk")) {
        if (Status s = validate_against_schema(doc["walk"], "walk", path); !s) {
            Error e = s.error();
            e.where = "/walk" + (e.where == "/" ? "" : e.where);
            return e;
        }
        if (Status s = parse_walk(doc["walk"], path, shot.walk); !s) return s.error();
    }
    if (shot.dynamics == Dynamics::Walk && !doc.contains("walk"))
        return Error{path, "/dynamics", "\"walk\" dynamics need a \"walk\" section (schemas/walk.schema.json)"};
    if (doc.contains("solver")) {
        const json& s = doc["solver"];
        shot.solver = s.value("method", "spectral") == "superposition" ? PeriodicSolver::Superposition : PeriodicSolver::Spectral;
        shot.base_inertia = s.value("base_inertia", true);
        shot.error_px = s.value("error_px", shot.error_px);
    }
    if (doc.contains("loop")) {
        shot.period = doc["loop"].value("period", shot.period);
        shot.fps = doc["loop"].value("fps", shot.fps);
        shot.start_frame = doc["loop"].value("start_frame", shot.start_frame);
    }
    if (doc.contains("colour")) {
        const json& c = doc["colour"];
        if (c.contains("ocio_config")) {
            // "ocio://..." names one of OpenColorIO's built-in configs, not a file (ColourConfig
            // says when the library has none).
            const std::string cfg = c["ocio_config"].get<std::string>();
            if (cfg.rfind("ocio://", 0) == 0) {
                shot.ocio_config = cfg;
            } else {
                shot.ocio_config = resolve(cfg);
                if (Status s = require_file(path, "/colour/ocio_config", shot.ocio_config); !s) return s.error();
            }
        }
        shot.working_space = c.value("working_space", shot.working_space);
        shot.output_space = c.value("output_space", shot.output_space);
        shot.blend_painting = c.value("blend", std::string("linear")) == "painting";
        shot.display = c.value("display", shot.display);
        shot.view = c.value("view", shot.view);
        shot.look = c.value("look", shot.look);
    }
    auto& o = shot.outputs;
    o.directory = (fs::current_path() / "out" / shot.name).lexically_normal().string();
    if (doc.contains("outputs")) {
        const json& j = doc["outputs"];
        if (j.contains("directory")) o.directory = resolve(expand_output_name(j["directory"].get<std::string>(), shot));
        o.plates = j.value("plates", o.plates);
        o.motion = j.value("motion", o.motion);
        o.gltf = j.value("gltf", o.gltf);
        o.usd = j.value("usd", o.usd);
        // {name} is the one token an output name takes: a misspelt one ({nmae}) would otherwise
        // become part of every file name.
        for (const char* key : {"directory", "plates", "motion", "gltf", "usd"}) {
            if (!j.contains(key)) continue;
            const std::string v = j[key].get<std::string>();
            for (std::size_t a = v.find('{'); a != std::string::npos; a = v.find('{', a + 1)) {
                const std::size_t b = v.find('}', a);
                const std::string token = v.substr(a, b == std::string::npos ? std::string::npos : b - a + 1);
                if (token != "{name}")
                    return Error{path, std::string("/outputs/") + key,
                                 "'" + token + "' is not a token output names take (only {name}, the shot's name)" +
                                     (closest_match(token, {"{name}"}, 2).empty() ? "" : "; did you mean {name}?")};
            }
        }
        o.half = j.value("half", o.half);
        o.compression = j.value("compression", o.compression);
        o.dwa_level = j.value("dwa_level", o.dwa_level);
        o.zip_level = j.value("zip_level", o.zip_level);
        o.layer_parts = j.value("layer_parts", o.layer_parts);
        o.motion_vectors = j.value("motion_vectors", o.motion_vectors);
        o.layer_vectors = j.value("layer_vectors", o.layer_vectors);
        o.shutter_angle = j.value("shutter_angle", o.shutter_angle);
        o.shutter_samples = j.value("shutter_samples", o.shutter_samples);
        o.shutter_offset = j.value("shutter_offset", o.shutter_offset);
        o.preview = j.value("preview", o.preview);
        o.preview_gif = j.value("preview_gif", o.preview_gif);
        o.preview_burn_in = j.value("preview_burn_in", o.preview_burn_in);
        o.drop_frame = j.value("drop_frame", o.drop_frame);
        o.timecode = j.value("timecode", o.timecode);
        o.overscan = j.value("overscan", o.overscan);
        o.aces_container = j.value("aces_container", o.aces_container);
        if (j.contains("cryptomatte"))
            o.cryptomatte = j["cryptomatte"].is_boolean() ? (j["cryptomatte"].get<bool>() ? kDefaultCryptomatteRanks : 0)
                                                          : j["cryptomatte"].get<int>();
        if (j.contains("metadata"))
            for (const auto& [k, v] : j["metadata"].items()) o.metadata[k] = v.get<std::string>();
        if (const std::string why = drop_frame_refusal(shot.fps); o.drop_frame && !why.empty())
            return Error{path, "/outputs/drop_frame", why};
    }
    return shot;
}

}  // namespace

}  // namespace dyntex
