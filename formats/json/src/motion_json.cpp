#include "dyntex/formats/motion_json.hpp"

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <zlib.h>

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

namespace {

// CRC-32 (zlib's) of a sidecar's bytes, recorded in the motion file's "packed".
std::uint32_t sidecar_crc32(const std::string& bytes) {
    return static_cast<std::uint32_t>(
        crc32(0L, reinterpret_cast<const Bytef*>(bytes.data()), static_cast<uInt>(bytes.size())));
}

// Little-endian fixed-width fields and an MSB-first bit stream (layout: motion.schema.json "packed").
struct ByteWriter {
    std::string out;
    void u8(unsigned v) { out.push_back(static_cast<char>(v & 0xffu)); }
    void u16(unsigned v) { u8(v); u8(v >> 8); }
    void u32(std::uint32_t v) { for (int i = 0; i < 4; ++i) u8(static_cast<unsigned>(v >> (8 * i))); }
    void f32(float f) { u32(std::bit_cast<std::uint32_t>(f)); }
    // bits
    unsigned acc = 0;
    int nbits = 0;
    void bit(unsigned b) {
        acc = (acc << 1) | (b & 1u);
        if (++nbits == 8) { u8(acc); acc = 0; nbits = 0; }
    }
    void flush_bits() { while (nbits) bit(0); }
    // Exp-Golomb of order m of z >= 0: w = z + 2^m, n = floor(log2 w): (n - m) zeros, then w in n + 1 bits.
    void exp_golomb(std::uint64_t z, int m) {
        const std::uint64_t w = z + (std::uint64_t{1} << m);
        const int n = static_cast<int>(std::bit_width(w)) - 1;
        for (int i = 0; i < n - m; ++i) bit(0);
        for (int i = n; i >= 0; --i) bit(static_cast<unsigned>((w >> i) & 1u));
    }
};

struct ByteReader {
    const std::string& in;
    std::size_t pos = 0;
    int bitpos = 8;  // bits of in[pos - 1] still unread: 8 - bitpos
    bool bad = false;
    unsigned u8() {
        if (pos >= in.size()) { bad = true; return 0; }
        return static_cast<unsigned char>(in[pos++]);
    }
    unsigned u16() { const unsigned a = u8(); return a | (u8() << 8); }
    std::uint32_t u32() {
        std::uint32_t v = 0;
        for (int i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(u8()) << (8 * i);
        return v;
    }
    float f32() { return std::bit_cast<float>(u32()); }
    unsigned cur = 0;
    unsigned bit() {
        if (bitpos == 8) { cur = u8(); bitpos = 0; }
        return (cur >> (7 - bitpos++)) & 1u;
    }
    void align() { bitpos = 8; }
    std::uint64_t exp_golomb(int m) {
        int zeros = 0;
        while (!bad && bit() == 0)
            if (++zeros > 62 - m) { bad = true; return 0; }
        std::uint64_t w = 1;
        for (int i = 0; i < zeros + m && !bad; ++i) w = (w << 1) | bit();
        return w - (std::uint64_t{1} << m);
    }
};

constexpr char kMagic[4] = {'D', 'T', 'X', 'Q'};

std::uint64_t zigzag(long long v) { return v >= 0 ? 2 * static_cast<std::uint64_t>(v) : 2 * static_cast<std::uint64_t>(-(v + 1)) + 1; }
long long unzigzag(std::uint64_t z) { return z % 2 == 0 ? static_cast<long long>(z / 2) : -static_cast<long long>(z / 2) - 1; }

int exp_golomb_bits(std::uint64_t z, int m) { return 2 * (static_cast<int>(std::bit_width(z + (std::uint64_t{1} << m))) - 1) - m + 1; }

}  // namespace

std::string pack_motion_channels(const Motion& m) {
    if (m.channels.empty()) return {};
    std::vector<std::vector<std::uint64_t>> codes(m.channels.size());
    for (std::size_t i = 0; i < m.channels.size(); ++i) {
        const Channel& c = m.channels[i];
        const bool bone = c.kind == ChannelKind::BoneAngle || c.kind == ChannelKind::BoneLocalAngle;
        if (!bone || c.is_sampled() || !(c.step > 0) || c.harmonics.size() > 0xffff || c.index < 0) return {};
        const float st = static_cast<float>(c.step), mean = static_cast<float>(c.mean);
        if (static_cast<double>(st) != c.step || static_cast<double>(mean) != c.mean) return {};
        for (const auto& h : c.harmonics)
            for (double v : {h.real(), h.imag()}) {
                const double q = v / c.step;
                if (!(std::abs(q) < 1e15) || std::nearbyint(q) != q || std::nearbyint(q) * c.step != v) return {};
                codes[i].push_back(zigzag(static_cast<long long>(q)));
            }
    }
    ByteWriter w;
    for (char ch : kMagic) w.u8(static_cast<unsigned char>(ch));
    w.u32(1);
    w.u32(static_cast<std::uint32_t>(m.channels.size()));
    for (std::size_t i = 0; i < m.channels.size(); ++i) {
        const Channel& c = m.channels[i];
        // The order that codes this channel shortest, searched around log2 of the mean code.
        double mean_z = 0;
        for (std::uint64_t z : codes[i]) mean_z += static_cast<double>(z);
        mean_z /= static_cast<double>(std::max<std::size_t>(1, codes[i].size()));
        const int guess = mean_z >= 1 ? static_cast<int>(std::log2(mean_z)) : 0;
        int best_m = 0;
        long best = -1;
        for (int order = std::max(0, guess - 3); order <= std::min(40, guess + 1); ++order) {
            long bits = 0;
            for (std::uint64_t z : codes[i]) bits += exp_golomb_bits(z, order);
            if (best < 0 || bits < best) { best = bits; best_m = order; }
        }
        w.u8(c.kind == ChannelKind::BoneLocalAngle ? 1 : 0);
        w.u32(static_cast<std::uint32_t>(c.index));
        w.u32(static_cast<std::uint32_t>(c.kind == ChannelKind::BoneLocalAngle ? c.parent : -1));
        w.f32(static_cast<float>(c.mean));
        w.f32(static_cast<float>(c.step));
        w.u16(static_cast<unsigned>(c.harmonics.size()));
        w.u8(static_cast<unsigned>(best_m));
        for (std::uint64_t z : codes[i]) w.exp_golomb(z, best_m);
        w.flush_bits();
    }
    return w.out;
}

Result<std::vector<Channel>> unpack_motion_channels(const std::string& bytes, const std::string& file) {
    ByteReader r{bytes};
    for (char ch : kMagic)
        if (r.u8() != static_cast<unsigned char>(ch) || r.bad) return Error{file, "bytes 0-3", "not a dyntex packed motion (magic DTXQ)"};
    const std::uint32_t version = r.u32();
    if (version != 1) return Error{file, "bytes 4-7", "packed motion version " + std::to_string(version) + " (this reader knows 1)"};
    const std::uint32_t count = r.u32();
    if (r.bad || count > bytes.size()) return Error{file, "bytes 8-11", "bad channel count"};
    std::vector<Channel> out(count);
    for (std::uint32_t i = 0; i < count; ++i) {
        Channel& c = out[i];
        const std::string where = "channel " + std::to_string(i) + " (byte " + std::to_string(r.pos) + ")";
        const unsigned kind = r.u8();
        if (kind > 1) return Error{file, where, "unknown channel kind " + std::to_string(kind)};
        c.kind = kind == 1 ? ChannelKind::BoneLocalAngle : ChannelKind::BoneAngle;
        c.index = static_cast<int>(r.u32());
        c.parent = static_cast<int>(static_cast<std::int32_t>(r.u32()));
        c.mean = r.f32();
        c.step = r.f32();
        const unsigned K = r.u16();
        const int order = static_cast<int>(r.u8());
        if (order > 40) return Error{file, where, "bad Exp-Golomb order"};
        if (kind == 1 && (c.parent < 0 || c.parent == c.index)) return Error{file, where, "bad parent bone"};
        c.harmonics.resize(K);
        for (unsigned k = 0; k < K; ++k) {
            const double re = static_cast<double>(unzigzag(r.exp_golomb(order)));
            const double im = static_cast<double>(unzigzag(r.exp_golomb(order)));
            c.harmonics[k] = {re * c.step, im * c.step};
        }
        r.align();
        if (r.bad) return Error{file, where, "the file ends inside this channel (truncated)"};
    }
    if (r.pos != bytes.size()) return Error{file, "byte " + std::to_string(r.pos), "trailing bytes after the last channel"};
    return out;
}

namespace {

ojson motion_doc(const Motion& m, const RigData& rig, const nlohmann::json& extra_info, bool with_channels) {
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
    for (const Channel& c : with_channels ? m.channels : std::vector<Channel>{}) {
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
    return doc;
}

std::string sidecar_path(const std::string& path) { return path + ".bin"; }

}  // namespace

std::string motion_to_string(const Motion& m, const RigData& rig, const nlohmann::json& extra_info) {
    return motion_doc(m, rig, extra_info, true).dump() + "\n";
}

Status write_motion(const std::string& path, const Motion& m, const RigData& rig, const nlohmann::json& extra_info) {
    // JSON has no NaN or infinity: such a file could not be read back.
    if (const int c = first_non_finite_channel(m); c >= 0)
        return Error{path, "/channels/" + std::to_string(c), "holds a value that is not a finite number; nothing written"};
    const std::string bin = pack_motion_channels(m);
    if (bin.empty()) return write_file_atomic(path, motion_to_string(m, rig, extra_info));
    // Packed: the sidecar and the JSON that names it are one set of files, renamed into place
    // together, the sidecar first (a reader never sees a JSON whose sidecar is missing, and a
    // failed write leaves neither). The ratio counts the JSON's own bytes too, so settle its
    // length.
    const std::string bin_path = sidecar_path(path);
    Result<TemporaryFileSet> set = TemporaryFileSet::beside(path);
    if (!set) return set.error();
    const std::string bin_name = std::filesystem::path(bin_path).filename().string();
    const std::string json_name = std::filesystem::path(path).filename().string();
    if (Status st = set->write(bin_name, bin); !st) return st;
    const long frames = motion_frame_count(m.period, m.fps, true);  // the packed form is a loop's
    const double positions = static_cast<double>(frames) * static_cast<double>(rig.nodes.size()) * 2.0 * 4.0;
    ojson doc = motion_doc(m, rig, extra_info, false);
    doc["packed"] = ojson{{"file", bin_name},
                          {"encoding", "dyntex.fourier-exp-golomb"}, {"version", 1}, {"bytes", bin.size()},
                          {"crc32", sidecar_crc32(bin)}};
    std::string text;
    std::size_t json_bytes = 0;
    for (int i = 0; i < 4; ++i) {
        const double motion_bytes = static_cast<double>(bin.size() + json_bytes);
        const double ratio = std::round(positions / motion_bytes * 1e4) / 1e4;
        doc["compression_ratio"] = ratio;
        doc["compression"] = ojson{{"ratio", ratio},
                                   {"compared", "bytes of float32 x, y of every node at every frame (frames x nodes x 8) "
                                                "over the bytes of this JSON file plus its packed sidecar"},
                                   {"positions_bytes", static_cast<long long>(positions)},
                                   {"motion_bytes", static_cast<long long>(motion_bytes)},
                                   {"frames", frames}};
        text = doc.dump() + "\n";
        if (text.size() == json_bytes) break;
        json_bytes = text.size();
    }
    if (Status st = set->write(json_name, text); !st) return st;
    return set->commit({bin_name, json_name});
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
    // The rig it was baked for (motion_fits_rig() compares it with a shot's; the schema wants
    // both or neither).
    if (j.contains("node_count")) {
        m.rig_node_count = j.at("node_count").get<int>();
        for (const auto& b : j.at("bones")) m.rig_bones.push_back({b[0].get<int>(), b[1].get<int>()});
    }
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
    if (j.contains("packed")) {
        const auto& pk = j.at("packed");
        const std::string bin = (std::filesystem::path(path).parent_path() / pk.at("file").get<std::string>()).string();
        std::ifstream f(bin, std::ios::binary);
        if (!f) return Error{path, "/packed/file", "cannot open the packed sidecar '" + bin + "'"};
        std::stringstream ss;
        ss << f.rdbuf();
        const std::string bytes = ss.str();
        if (pk.contains("bytes") && pk.at("bytes").get<std::size_t>() != bytes.size())
            return Error{bin, "size", "has " + std::to_string(bytes.size()) + " bytes, the motion file says " +
                                          std::to_string(pk.at("bytes").get<std::size_t>())};
        // The sidecar of another bake (one file of the pair copied over, the other not) is as
        // long as this one's more often than not: its checksum tells them apart.
        if (pk.contains("crc32") && pk.at("crc32").get<std::uint32_t>() != sidecar_crc32(bytes)) {
            char got[16], want[16];
            std::snprintf(got, sizeof got, "%08x", sidecar_crc32(bytes));
            std::snprintf(want, sizeof want, "%08x", pk.at("crc32").get<std::uint32_t>());
            return Error{bin, "crc32", std::string("its checksum ") + got + " is not the " + want +
                                           " the motion file records: the .json and .bin come from different bakes "
                                           "(keep the two files of one bake together, or bake again)"};
        }
        Result<std::vector<Channel>> chs_packed = unpack_motion_channels(bytes, bin);
        if (!chs_packed) return chs_packed.error();
        const std::size_t nbones = j.contains("bones") ? j["bones"].size() : SIZE_MAX;
        for (std::size_t i = 0; i < chs_packed->size(); ++i) {
            const Channel& c = (*chs_packed)[i];
            if (static_cast<std::size_t>(c.index) >= nbones ||
                (c.kind == ChannelKind::BoneLocalAngle && static_cast<std::size_t>(c.parent) >= nbones))
                return Error{bin, "channel " + std::to_string(i), "index or parent is not one of the motion's bones"};
        }
        for (Channel& c : chs_packed.value()) m.channels.push_back(std::move(c));
    }
    return m;
}

}  // namespace dyntex
