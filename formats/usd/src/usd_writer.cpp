#include "dyntex/formats/usd_writer.hpp"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <memory>

#include "dyntex/core/pose.hpp"
#include "dyntex/formats/atomic_file.hpp"
#include "dyntex/formats/usdz_package.hpp"

namespace fs = std::filesystem;

namespace dyntex {
namespace {

// Text goes to the sink in ~256 KB pieces: small enough to be still in cache (L2) when the kernel
// copies it into the file and zlib sums it (bamboo pointcache, one core: 8 MB pieces 0.76-0.86 s
// CPU, 1 MB 0.67 s, 256 KB 0.60 s, 128 KB no better), large enough to make few system calls.
constexpr std::size_t kFlushBytes = std::size_t{256} << 10;

/// Text builder with fixed, locale-free number formatting (shortest round-trip form), in one
/// growing buffer (not zero-filled: the pointcache writes straight into it) that is handed to a
/// sink whenever it passes kFlushBytes.
class Out {
public:
    explicit Out(const TextSink& sink) : sink_(sink) {}
    Out& operator<<(std::string_view t) {
        char* p = reserve(t.size());
        std::memcpy(p, t.data(), t.size());
        size_ += t.size();
        return *this;
    }
    Out& operator<<(const std::string& t) { return *this << std::string_view(t); }
    Out& operator<<(const char* t) { return *this << std::string_view(t); }
    Out& operator<<(char c) { *reserve(1) = c; ++size_; return *this; }
    template <class T>
    Out& put_chars(T v) {
        char* p = reserve(32);
        size_ = static_cast<std::size_t>(std::to_chars(p, p + 32, v).ptr - buf_.get());
        return *this;
    }
    Out& num(double v) { return put_chars(v == 0 ? 0.0 : v); }  // no "-0"
    Out& numf(double v) {
        const float f = static_cast<float>(v);
        return put_chars(f == 0 ? 0.0f : f);
    }
    Out& integer(long v) { return put_chars(v); }
    template <class F>
    Out& list(std::size_t n, F&& each) {
        *this << '[';
        for (std::size_t i = 0; i < n; ++i) {
            if (i) *this << ", ";
            each(i);
            if ((i & 1023) == 1023) maybe_flush();
        }
        return *this << ']';
    }
    Out& vec3f(const glm::dvec3& v) { *this << '('; numf(v.x) << ", "; numf(v.y) << ", "; numf(v.z) << ')'; return *this; }
    /// matrix4d rows: USD is row-vector, so its rows are glm's (column-major) columns.
    Out& matrix(const glm::dmat4& m) {
        *this << '(';
        for (int c = 0; c < 4; ++c) {
            *this << (c ? ", (" : "(");
            for (int r = 0; r < 4; ++r) { if (r) *this << ", "; num(m[c][r]); }
            *this << ')';
        }
        return *this << ')';
    }

    /// Room for n more bytes at the end; write them, then commit(end).
    char* reserve(std::size_t n) {
        if (size_ + n > cap_) grow(size_ + n);
        return buf_.get() + size_;
    }
    void commit(const char* end) { size_ = static_cast<std::size_t>(end - buf_.get()); }
    void maybe_flush() { if (size_ >= kFlushBytes) (void)flush(); }  // the error is kept for the final flush
    Status flush() {
        if (status_ && size_) status_ = sink_(std::string_view(buf_.get(), size_));
        size_ = 0;
        return status_;
    }

private:
    void grow(std::size_t need) {
        std::size_t cap = std::max<std::size_t>(cap_ * 2, std::max(need, kFlushBytes + (std::size_t{1} << 20)));
        std::unique_ptr<char[]> b(new char[cap]);
        if (size_) std::memcpy(b.get(), buf_.get(), size_);
        buf_ = std::move(b);
        cap_ = cap;
    }
    const TextSink& sink_;
    std::unique_ptr<char[]> buf_;
    std::size_t size_ = 0, cap_ = 0;
    Status status_;
};

// ---- pointcache: fixed-point points -----------------------------------------------------------

constexpr double kFixedScale = 1e5;  // 10^kPointCacheDecimals
static_assert(kPointCacheDecimals == 5, "put_fixed writes five decimals");

constexpr char kDigitPairs[] =
    "0001020304050607080910111213141516171819202122232425262728293031323334353637383940414243444546474849"
    "5051525354555657585960616263646566676869707172737475767778798081828384858687888990919293949596979899";

/// n / 10^5 as decimal text with all five decimals ("-1.23450", "0.00001"; "3" when whole, no
/// "-0"). Trailing zeros are kept: stripping them saved ~1% of the bytes for an unpredictable
/// branch per number. The sign is written branch-free (coordinates change sign at random).
inline char* put_fixed(char* p, std::int32_t n) {
    const std::uint32_t neg = static_cast<std::uint32_t>(n) >> 31;
    *p = '-';
    p += neg;
    const std::uint32_t u = neg ? 0u - static_cast<std::uint32_t>(n) : static_cast<std::uint32_t>(n);
    const std::uint32_t ip = u / 100000, fp = u % 100000;
    if (ip < 10) *p++ = static_cast<char>('0' + ip);
    else p = std::to_chars(p, p + 12, ip).ptr;
    if (fp) {
        p[0] = '.';
        p[1] = static_cast<char>('0' + fp / 10000);
        std::memcpy(p + 2, kDigitPairs + 2 * ((fp / 100) % 100), 2);
        std::memcpy(p + 4, kDigitPairs + 2 * (fp % 100), 2);
        p += 6;
    }
    return p;
}

/// Nearest integer, halves away from zero (inline: no libm call in the per-vertex loop). Export
/// coordinates are metres, so |v| * 10^5 stays far inside int32 (deform_fixed checks).
inline std::int32_t round_fixed(double scaled) { return static_cast<std::int32_t>(scaled < 0 ? scaled - 0.5 : scaled + 0.5); }
inline std::int32_t to_fixed(double v) { return round_fixed(v * kFixedScale); }

/// Per bone, at one time: the renderer's skinning map (px -> px) followed by the export mapping,
/// in fixed-point units: (X, Y) * 10^5 = A (x_px, y_px, 1) with
///   X = (x - origin.x) / ppm,  Y = -(y - origin.y) / ppm   (export_scene.hpp).
struct FixedAffine {
    double ax, bx, cx, ay, by, cy;
};

std::vector<FixedAffine> fixed_affines(const ExportScene& s, const Pose& pose) {
    const std::vector<glm::dmat3> mats = bone_skinning_matrices(s.rig, pose);
    const double k = kFixedScale / s.pixels_per_metre;
    std::vector<FixedAffine> out(mats.size());
    for (std::size_t b = 0; b < mats.size(); ++b) {
        const glm::dmat3& m = mats[b];  // q = m * (x, y, 1): column-major
        out[b] = {k * m[0][0], k * m[1][0], k * (m[2][0] - s.origin_px.x),
                  -k * m[0][1], -k * m[1][1], -k * (m[2][1] - s.origin_px.y)};
    }
    return out;
}

/// A card mesh's influences flattened for the per-frame loop. Linear blend skinning of the cards
/// (method.md 5), as deformed_points and the renderer do:
///   v = sum_i (w_i / sum_j w_j) M_b_i (rest, 1)
struct FlatSkin {
    std::vector<std::uint32_t> first;  ///< per vertex, into bone/weight; size nv + 1
    std::vector<int> bone;
    std::vector<double> weight;
    std::vector<glm::dvec2> rest;      ///< px
};

FlatSkin flatten(const CardMesh& m) {
    FlatSkin f;
    f.first.reserve(m.vertices.size() + 1);
    f.rest.reserve(m.vertices.size());
    for (const CardVertex& v : m.vertices) {
        f.first.push_back(static_cast<std::uint32_t>(f.bone.size()));
        f.rest.push_back(v.rest);
        double sum = 0;
        for (int i = 0; i < kMaxInfluences; ++i)
            if (v.weights[i] > 0) sum += v.weights[i];
        for (int i = 0; i < kMaxInfluences; ++i) {
            if (!(v.weights[i] > 0)) continue;
            f.bone.push_back(v.bones[i]);
            f.weight.push_back(static_cast<double>(v.weights[i]) / sum);
        }
    }
    f.first.push_back(static_cast<std::uint32_t>(f.bone.size()));
    return f;
}

/// Fixed-point XY of every vertex under the bone maps `a` (per bone); vertices without
/// influences, or all of them when `a` is null, take `rest_map` (the export mapping alone).
/// False when a point lies beyond the fixed-point range (+-21 km).
[[nodiscard]] bool deform_fixed(const FlatSkin& f, const FixedAffine* a, const FixedAffine& rest_map, std::vector<std::int32_t>& xy) {
    const std::size_t nv = f.rest.size();
    xy.resize(2 * nv);
    bool ok = true;
    for (std::size_t v = 0; v < nv; ++v) {
        const double x = f.rest[v].x, y = f.rest[v].y;
        double X = 0, Y = 0;
        const std::uint32_t e = f.first[v + 1];
        if (!a || f.first[v] == e) {
            X = rest_map.ax * x + rest_map.bx * y + rest_map.cx;
            Y = rest_map.ay * x + rest_map.by * y + rest_map.cy;
        }
        for (std::uint32_t i = a ? f.first[v] : e; i < e; ++i) {
            const FixedAffine& m = a[f.bone[i]];
            const double w = f.weight[i];
            X += w * (m.ax * x + m.bx * y + m.cx);
            Y += w * (m.ay * x + m.by * y + m.cy);
        }
        const bool in = std::abs(X) < 2.1e9 && std::abs(Y) < 2.1e9;  // false for NaN too
        ok &= in;
        xy[2 * v] = in ? round_fixed(X) : 0;  // (no out-of-range double -> int conversion)
        xy[2 * v + 1] = in ? round_fixed(Y) : 0;
    }
    return ok;
}

/// "[(x,y,z),(x,y,z),...]" of fixed-point XY and a constant, preformatted z; updates the bounds.
void put_fixed_points(Out& o, const std::vector<std::int32_t>& xy, std::string_view z, std::int32_t lo[2], std::int32_t hi[2]) {
    const std::size_t nv = xy.size() / 2;
    o << '[';
    const std::size_t per = 2 * 24 + z.size() + 8;
    std::size_t v = 0;
    while (v < nv) {
        const std::size_t n = std::min<std::size_t>(nv - v, 2048);
        char* p = o.reserve(n * per);
        for (const std::size_t end = v + n; v < end; ++v) {
            const std::int32_t X = xy[2 * v], Y = xy[2 * v + 1];
            lo[0] = std::min(lo[0], X); hi[0] = std::max(hi[0], X);
            lo[1] = std::min(lo[1], Y); hi[1] = std::max(hi[1], Y);
            if (v) *p++ = ',';
            *p++ = '(';
            p = put_fixed(p, X);
            *p++ = ',';
            p = put_fixed(p, Y);
            *p++ = ',';
            std::memcpy(p, z.data(), z.size());
            p += z.size();
            *p++ = ')';
        }
        o.commit(p);
        o.maybe_flush();
    }
    o << ']';
}

// A USD string literal of any UTF-8 text: quotes, backslashes and control characters escaped.
std::string usd_string(const std::string& v) {
    std::string out = "\"";
    for (const char c : v) {
        const auto u = static_cast<unsigned char>(c);
        if (c == '"' || c == '\\') out += '\\', out += c;
        else if (c == '\n') out += "\\n";
        else if (u < 0x20 || u == 0x7f) {
            char hex[5];
            std::snprintf(hex, sizeof hex, "\\x%02x", u);
            out += hex;
        } else out += c;
    }
    return out + '"';
}

std::string quoted_tokens(const std::vector<std::string>& v) {
    std::string out = "[";
    for (std::size_t i = 0; i < v.size(); ++i) out += (i ? ", \"" : "\"") + v[i] + "\"";
    return out + "]";
}

void write_material(Out& o, const std::string& looks, const std::string& name, const std::string& file, const std::string& alpha_mode,
                    float opacity) {
    const std::string mat = looks + "/" + name;
    o << "        def Material \"" << name << "\"\n        {\n"
      << "            token outputs:surface.connect = <" << mat << "/Surface.outputs:surface>\n\n"
      << "            def Shader \"Surface\"\n            {\n"
      << "                uniform token info:id = \"UsdPreviewSurface\"\n"
      // Unlit, as the painting is: the texture is the emission and nothing is diffuse, so the
      // card looks as painted whatever lights the scene has (the glTF's KHR_materials_unlit).
      << "                color3f inputs:diffuseColor = (0, 0, 0)\n"
      << "                color3f inputs:emissiveColor.connect = <" << mat << "/Texture.outputs:rgb>\n"
      << "                float inputs:metallic = 0\n";
    if (alpha_mode != "OPAQUE") o << "                float inputs:opacity.connect = <" << mat << "/Texture.outputs:a>\n";
    if (alpha_mode == "MASK") o << "                float inputs:opacityThreshold = 0.5\n";
    o << "                float inputs:roughness = 1\n"
      << "                token outputs:surface\n            }\n\n"
      << "            def Shader \"Texture\"\n            {\n"
      << "                uniform token info:id = \"UsdUVTexture\"\n"
      << "                asset inputs:file = @./" << file << "@\n"
      << "                token inputs:sourceColorSpace = \"sRGB\"\n";
    // The layer's opacity scales the texture's alpha (UsdUVTexture's scale, per channel).
    if (opacity < 1.0f) {
        o << "                float4 inputs:scale = (1, 1, 1, ";
        o.numf(opacity) << ")\n";
    }
    o
      << "                float2 inputs:st.connect = <" << mat << "/St.outputs:result>\n"
      << "                token inputs:wrapS = \"clamp\"\n"
      << "                token inputs:wrapT = \"clamp\"\n"
      << "                float outputs:a\n"
      << "                float3 outputs:rgb\n            }\n\n"
      << "            def Shader \"St\"\n            {\n"
      << "                uniform token info:id = \"UsdPrimvarReader_float2\"\n"
      << "                string inputs:varname = \"st\"\n"
      << "                float2 outputs:result\n            }\n        }\n";
}

}  // namespace

Status stream_usda(const ExportScene& s, UsdMode mode, const std::string& texture_stem, const TextSink& sink) {
    const ExportSkeleton sk = build_export_skeleton(s);
    const std::size_t nj = sk.joint_bone.size();
    const std::vector<std::string> names = mesh_names(s);
    std::vector<std::string> root_taken;
    const std::string root_name = sanitise_identifier(s.name, root_taken);
    const std::string root = "/" + root_name;
    const int nf = loop_frames(s);
    const bool skel = mode == UsdMode::Skel && nj > 0;
    const bool animated = nf > 0;
    // Time codes: frame k of the loop is start_frame + k; timeCodesPerSecond = N / period (a
    // walk's frames are 1 / fps apart: key_time()).
    const double tcps = animated && s.motion.periodic ? nf / s.period : s.fps;

    Out o(sink);
    o << "#usda 1.0\n(\n    defaultPrim = \"" << root_name << "\"\n"
      << "    doc = \"dyntex export of '" << root_name << "' (" << (skel ? "UsdSkel" : "point cache") << ")\"\n"
      << "    endTimeCode = ";
    o.integer(s.start_frame + nf) << "\n    framesPerSecond = ";
    o.num(s.fps) << "\n    metersPerUnit = 1\n    startTimeCode = ";
    o.integer(s.start_frame) << "\n    timeCodesPerSecond = ";
    o.num(tcps) << "\n    upAxis = \"Y\"\n)\n\n";

    const std::string skel_path = root + "/Rig";
    const std::string anim_path = root + "/Anim";
    if (skel) {
        o << "def SkelRoot \"" << root_name << "\" (\n    kind = \"component\"\n)\n{\n";
        o << "    def Skeleton \"Rig\" (\n        prepend apiSchemas = [\"SkelBindingAPI\"]\n    )\n    {\n";
        o << "        uniform token[] joints = " << quoted_tokens(sk.paths) << "\n";
        o << "        uniform matrix4d[] bindTransforms = ";
        o.list(nj, [&](std::size_t j) { o.matrix(sk.bind_world[j]); }) << "\n";
        o << "        uniform matrix4d[] restTransforms = ";
        o.list(nj, [&](std::size_t j) { o.matrix(sk.rest_local[j].matrix()); }) << "\n";
        if (animated) o << "        rel skel:animationSource = <" << anim_path << ">\n";
        o << "    }\n\n";
        if (animated) {
            std::vector<std::vector<JointTRS>> frames;
            for (int k = 0; k < nf; ++k) frames.push_back(joint_locals_at(s, sk, key_time(s, k)));
            // A loop's last frame is its first, exactly; a walk that does not loop ends where it ends.
            frames.push_back(s.motion.periodic ? frames.front() : joint_locals_at(s, sk, key_time(s, nf)));
            auto samples = [&](const char* decl, auto&& value) {
                o << "        " << decl << ".timeSamples = {\n";
                for (std::size_t k = 0; k < frames.size(); ++k) {
                    o << "            ";
                    o.integer(s.start_frame + static_cast<long>(k)) << ": ";
                    o.list(nj, [&](std::size_t j) { value(frames[k][j]); }) << ",\n";
                    o.maybe_flush();
                }
                o << "        }\n";
            };
            o << "    def SkelAnimation \"Anim\"\n    {\n";
            o << "        uniform token[] joints = " << quoted_tokens(sk.paths) << "\n";
            samples("quatf[] rotations", [&](const JointTRS& t) {
                o << '('; o.numf(t.rotation.w) << ", "; o.numf(t.rotation.x) << ", "; o.numf(t.rotation.y) << ", "; o.numf(t.rotation.z) << ')';
            });
            samples("half3[] scales", [&](const JointTRS& t) { o.vec3f(t.scale); });
            samples("float3[] translations", [&](const JointTRS& t) { o.vec3f(t.translation); });
            o << "    }\n\n";
        }
    } else {
        o << "def Xform \"" << root_name << "\" (\n    kind = \"component\"\n)\n{\n";
    }

    // Pointcache: the bone maps of every key, shared by all meshes; the rest map for still vertices.
    const double kf = kFixedScale / s.pixels_per_metre;
    const FixedAffine rest_map{kf, 0, -kf * s.origin_px.x, 0, -kf, kf * s.origin_px.y};
    std::vector<std::vector<FixedAffine>> frame_maps;
    if (!skel && animated)
        for (int k = 0; k <= nf; ++k)
            frame_maps.push_back(k == nf && s.motion.periodic
                                     ? frame_maps.front()
                                     : fixed_affines(s, s.motion.evaluate(key_time(s, k), s.rig.bones.size(), s.rig.nodes.size())));

    const std::string looks = root + "/Looks";
    // Layer groups as Scopes around their meshes (a Scope has no transform: UsdSkel ignores the
    // transforms above a skinned mesh, so a group is only there to organise); the PSD's own name
    // of the group in its customData, key path "dyntex:group". i0..i3: the indents of a mesh.
    const std::vector<std::vector<std::string>> scopes = group_scopes(s, names);
    std::size_t depth = 0;  // group scopes the writer is inside: scopes[last][0 .. depth)
    std::size_t last = 0;
    std::string i0, i1, i2, i3;
    auto indent = [&] {
        i0 = std::string(4 * (depth + 1), ' '), i1 = i0 + "    ", i2 = i1 + "    ", i3 = i2 + "    ";
    };
    indent();
    for (const std::size_t m : grouped_mesh_order(scopes)) {
        const std::vector<std::string>& want = scopes[m];
        std::size_t common = 0;
        while (common < depth && common < want.size() && scopes[last][common] == want[common]) ++common;
        for (; depth > common; indent()) o << std::string(4 * depth--, ' ') << "}\n\n";
        const std::string& path = s.layers[static_cast<std::size_t>(s.meshes[m].layer)].group_path;
        for (; depth < want.size(); indent()) {
            std::size_t end = 0;  // the group's own path: the first depth + 1 names of `path`
            for (std::size_t k = 0; k <= depth; ++k) end = path.find('/', end + (k ? 1 : 0));
            const std::string group = path.substr(0, end);
            o << i0 << "def Scope \"" << want[depth] << "\" (\n" << i1 << "customData = {\n" << i2 << "dictionary dyntex = {\n";
            // A group that composites as one picture says how (its cards already carry its fade).
            for (const LayerGroup& g : s.groups)
                if (g.name == group) {
                    o << i3 << "string blend = \"" << group_blend_name(g) << "\"\n"
                      << i3 << "float opacity = ";
                    o.numf(g.opacity) << "\n";
                }
            o << i3 << "string group = " << usd_string(group) << "\n" << i2 << "}\n" << i1 << "}\n" << i0 << ")\n" << i0 << "{\n";
            ++depth;
        }
        last = m;
        const CardMesh& cm = s.meshes[m];
        const SkinWeights sw = export_weights(s, sk, cm);
        const bool bind = skel && sw.skinned;
        // Without a skeleton (pointcache) each card's points lie in its layer's plane, z = 0, and
        // a translate puts the plane at its depth: one number per mesh instead of one per point.
        const bool planar = !skel;
        const double layer_z = to_export_space(s, {0, 0}, cm.layer).z;
        std::vector<glm::dvec3> rest = rest_points(s, cm);
        if (planar)
            for (glm::dvec3& q : rest) q.z = 0;
        const std::size_t nv = rest.size();
        std::vector<std::string> schemas;
        if (bind) schemas.push_back("SkelBindingAPI");
        schemas.push_back("MaterialBindingAPI");
        o << i0 << "def Mesh \"" << names[m] << "\" (\n" << i1 << "prepend apiSchemas = " << quoted_tokens(schemas) << "\n";
        // USD has no blend modes: a layer's non-normal mode goes along as metadata (key path
        // "dyntex:blend"), and the layer's own name where the prim's (an identifier) differs
        // ("dyntex:layer"), as the plates' parts say.
        const ExportTexture& layer = s.layers[static_cast<std::size_t>(cm.layer)];
        if (layer.blend != BlendMode::Normal || layer.name != names[m]) {
            o << i1 << "customData = {\n" << i2 << "dictionary dyntex = {\n";
            if (layer.blend != BlendMode::Normal) o << i3 << "string blend = \"" << blend_mode_name(layer.blend) << "\"\n";
            if (layer.name != names[m]) o << i3 << "string layer = " << usd_string(layer.name) << "\n";
            o << i2 << "}\n" << i1 << "}\n";
        }
        o << i0 << ")\n" << i0 << "{\n";
        o << i1 << "uniform bool doubleSided = 1\n";
        o << i1 << "int[] faceVertexCounts = ";
        o.list(cm.triangles.size(), [&](std::size_t) { o << '3'; }) << "\n";
        o << i1 << "int[] faceVertexIndices = ";
        o.list(cm.triangles.size() * 3, [&](std::size_t i) { o.integer(cm.triangles[i / 3][i % 3]); }) << "\n";
        o << i1 << "rel material:binding = <" << looks << "/" << names[m] << ">\n";
        if (planar && layer_z != 0) {
            o << i1 << "double3 xformOp:translate = (0, 0, ";
            o.num(layer_z) << ")\n" << i1 << "uniform token[] xformOpOrder = [\"xformOp:translate\"]\n";
        }
        auto point_list = [&](const std::vector<glm::dvec3>& p) { o.list(p.size(), [&](std::size_t v) { o.vec3f(p[v]); }); };
        if (!skel && animated && sw.skinned) {
            // Pointcache of a moving mesh: fixed-point x, y (kPointCacheDecimals), z = 0, rest as
            // the default value, then every key of the loop; the extent bounds them all.
            const FlatSkin flat = flatten(cm);
            std::vector<std::int32_t> xy, first;
            std::int32_t lo[2] = {INT32_MAX, INT32_MAX}, hi[2] = {INT32_MIN, INT32_MIN};
            const std::string_view z = "0";  // planar
            auto out_of_range = [&](int key) {
                return Error{s.name, "mesh '" + names[m] + "'" + (key < 0 ? std::string(", rest") : ", key " + std::to_string(key)),
                             "a point is not finite or beyond +-21 km: the pointcache's fixed-point range"};
            };
            if (!deform_fixed(flat, nullptr, rest_map, xy)) return out_of_range(-1);
            o << i1 << "point3f[] points = ";
            put_fixed_points(o, xy, z, lo, hi);
            o << "\n" << i1 << "point3f[] points.timeSamples = {\n";
            for (int k = 0; k <= nf; ++k) {
                if (k == nf && s.motion.periodic) xy = first;
                else if (!deform_fixed(flat, frame_maps[static_cast<std::size_t>(k)].data(), rest_map, xy)) return out_of_range(k);
                if (k == 0) first = xy;
                o << i2;
                o.integer(s.start_frame + k) << ": ";
                put_fixed_points(o, xy, z, lo, hi);
                o << ",\n";
            }
            o << i1 << "}\n" << i1 << "float3[] extent = [(";
            char* p = o.reserve(128);
            p = put_fixed(p, lo[0]); *p++ = ','; p = put_fixed(p, lo[1]); *p++ = ','; std::memcpy(p, z.data(), z.size()); p += z.size();
            *p++ = ')'; *p++ = ','; *p++ = ' '; *p++ = '(';
            p = put_fixed(p, hi[0]); *p++ = ','; p = put_fixed(p, hi[1]); *p++ = ','; std::memcpy(p, z.data(), z.size()); p += z.size();
            o.commit(p);
            o << ")]\n";
        } else {
            // Extent: rest bounds (skinned meshes: UsdSkel computes its own while animating).
            glm::dvec3 lo(1e300), hi(-1e300);
            for (const auto& q : rest) { lo = glm::min(lo, q); hi = glm::max(hi, q); }
            o << i1 << "point3f[] points = ";
            point_list(rest);
            o << "\n" << i1 << "float3[] extent = [";
            o.vec3f(lo) << ", ";
            o.vec3f(hi) << "]\n";
        }
        // UsdUVTexture's st origin is the image's bottom-left: v_usd = 1 - v.
        o << i1 << "texCoord2f[] primvars:st = ";
        o.list(nv, [&](std::size_t v) {
            o << '('; o.numf(cm.vertices[v].uv.x) << ", "; o.numf(1.0 - cm.vertices[v].uv.y) << ')';
        }) << " (\n" << i2 << "interpolation = \"vertex\"\n" << i1 << ")\n";
        if (bind) {
            o << i1 << "matrix4d primvars:skel:geomBindTransform = ";
            o.matrix(glm::dmat4(1.0)) << "\n";
            o << i1 << "int[] primvars:skel:jointIndices = ";
            o.list(nv * 4, [&](std::size_t i) { o.integer(sw.joints[i / 4][i % 4]); })
                << " (\n" << i2 << "elementSize = 4\n" << i2 << "interpolation = \"vertex\"\n" << i1 << ")\n";
            o << i1 << "float[] primvars:skel:jointWeights = ";
            o.list(nv * 4, [&](std::size_t i) { o.numf(sw.weights[i / 4][i % 4]); })
                << " (\n" << i2 << "elementSize = 4\n" << i2 << "interpolation = \"vertex\"\n" << i1 << ")\n";
            if (animated) o << i1 << "rel skel:animationSource = <" << anim_path << ">\n";
            o << i1 << "rel skel:skeleton = <" << skel_path << ">\n";
        }
        o << i1 << "uniform token subdivisionScheme = \"none\"\n" << i0 << "}\n\n";
        o.maybe_flush();
    }
    for (; depth > 0; --depth) o << std::string(4 * depth, ' ') << "}\n\n";

    o << "    def Scope \"Looks\"\n    {\n";
    std::vector<bool> done(s.layers.size(), false);
    for (std::size_t m = 0; m < s.meshes.size(); ++m) {
        const int l = s.meshes[m].layer;
        write_material(o, looks, names[m], texture_stem + "_" + names[m] + ".png", alpha_mode_for(s.layers[l]),
                           s.layers[l].opacity);
        done[l] = true;
    }
    o << "    }\n}\n";
    return o.flush();
}

std::string usda_text(const ExportScene& s, UsdMode mode, const std::string& texture_stem) {
    std::string text;
    (void)stream_usda(s, mode, texture_stem, [&](std::string_view piece) -> Status {
        text += piece;
        return {};
    });
    return text;
}

namespace {

/// Streams the text into file `tmp` (buffered by stdio); errors name `path`, the file it becomes.
Status write_text(const std::string& tmp, const std::string& path, const std::function<Status(const TextSink&)>& produce) {
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f) return Error{path, "", std::string("cannot create ") + tmp + ": " + std::strerror(errno)};
    Status st = produce([&](std::string_view piece) -> Status {
        if (std::fwrite(piece.data(), 1, piece.size(), f) != piece.size())
            return Error{path, "", std::string("write failed: ") + std::strerror(errno)};
        return {};
    });
    if (std::fclose(f) != 0 && st) st = Error{path, "", std::string("write failed: ") + std::strerror(errno)};
    return st;
}

}  // namespace

Status write_usda(const ExportScene& scene, const std::string& path, UsdMode mode) {
    if (Status st = validate_scene(scene); !st) return st;
    const fs::path p(path);
    const bool usdz = lower_extension(path) == ".usdz";
    if (lower_extension(path) != ".usda" && !usdz) return Error{path, "", "USD output must end in .usda or .usdz", 2};
    const std::string stem = p.stem().string();
    const std::vector<std::string> names = mesh_names(scene);
    std::vector<std::pair<std::string, std::vector<unsigned char>>> textures;  // file name, PNG bytes
    for (std::size_t m = 0; m < scene.meshes.size(); ++m) {
        Result<std::vector<unsigned char>> png = encode_png(scene.layers[scene.meshes[m].layer]);
        if (!png) return png.error();
        textures.emplace_back(stem + "_" + names[m] + ".png", std::move(png.value()));
    }
    auto bytes = [](const std::vector<unsigned char>& b) { return std::string_view(reinterpret_cast<const char*>(b.data()), b.size()); };
    if (!usdz) {
        // The .usda and its PNGs: one set of files, renamed into place together (the .usda last).
        Result<TemporaryFileSet> set = TemporaryFileSet::beside(path);
        if (!set) return set.error();
        std::vector<std::string> files;
        for (const auto& [file, png] : textures) {
            if (Status st = set->write(file, bytes(png)); !st) return st;
            files.push_back(file);
        }
        const std::string name = p.filename().string();
        if (Status st = write_text(set->path_of(name), path, [&](const TextSink& sink) { return stream_usda(scene, mode, stem, sink); });
            !st)
            return st;
        files.push_back(name);
        return set->commit(files);
    }
    // USDZ: the root layer first, then its textures at the same relative paths.
    if (Status st = make_parent_dirs(path); !st) return st;
    const std::string tmp = temporary_path_for(path);
    UsdzWriter zip;
    if (Status st = zip.open(tmp, path); !st) return st;
    if (Status st = zip.begin_file(stem + ".usda"); !st) return st;
    if (Status st = stream_usda(scene, mode, stem, [&](std::string_view piece) { return zip.append(piece); }); !st) return st;
    if (Status st = zip.end_file(); !st) return st;
    for (const auto& [file, png] : textures)
        if (Status st = zip.add_file(file, bytes(png)); !st) return st;
    if (Status st = zip.finish(); !st) return st;
    return commit_temporary(tmp, path);
}

}  // namespace dyntex
