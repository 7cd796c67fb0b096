#include "dyntex/formats/usd_writer.hpp"

#include <charconv>
#include <filesystem>

#include "dyntex/formats/atomic_file.hpp"

namespace fs = std::filesystem;

namespace dyntex {
namespace {

/// Text builder with fixed, locale-free number formatting (shortest round-trip form).
struct Out {
    std::string s;
    Out& operator<<(const std::string& t) { s += t; return *this; }
    Out& operator<<(const char* t) { s += t; return *this; }
    Out& operator<<(char c) { s += c; return *this; }
    Out& num(double v) {
        if (v == 0) v = 0;  // no "-0"
        char buf[32];
        auto r = std::to_chars(buf, buf + sizeof buf, v);
        s.append(buf, r.ptr);
        return *this;
    }
    Out& numf(double v) {
        float f = static_cast<float>(v);
        if (f == 0) f = 0;
        char buf[32];
        auto r = std::to_chars(buf, buf + sizeof buf, f);
        s.append(buf, r.ptr);
        return *this;
    }
    Out& integer(long v) {
        char buf[24];
        auto r = std::to_chars(buf, buf + sizeof buf, v);
        s.append(buf, r.ptr);
        return *this;
    }
    template <class F>
    Out& list(std::size_t n, F&& each) {
        s += '[';
        for (std::size_t i = 0; i < n; ++i) {
            if (i) s += ", ";
            each(i);
        }
        s += ']';
        return *this;
    }
    Out& vec3f(const glm::dvec3& v) { s += '('; numf(v.x); s += ", "; numf(v.y); s += ", "; numf(v.z); s += ')'; return *this; }
    /// matrix4d rows: USD is row-vector, so its rows are glm's (column-major) columns.
    Out& matrix(const glm::dmat4& m) {
        s += '(';
        for (int c = 0; c < 4; ++c) {
            s += c ? ", (" : "(";
            for (int r = 0; r < 4; ++r) { if (r) s += ", "; num(m[c][r]); }
            s += ')';
        }
        s += ')';
        return *this;
    }
};

std::string quoted_tokens(const std::vector<std::string>& v) {
    std::string out = "[";
    for (std::size_t i = 0; i < v.size(); ++i) out += (i ? ", \"" : "\"") + v[i] + "\"";
    return out + "]";
}

void write_material(Out& o, const std::string& looks, const std::string& name, const std::string& file, const std::string& alpha_mode) {
    const std::string mat = looks + "/" + name;
    o << "        def Material \"" << name << "\"\n        {\n"
      << "            token outputs:surface.connect = <" << mat << "/Surface.outputs:surface>\n\n"
      << "            def Shader \"Surface\"\n            {\n"
      << "                uniform token info:id = \"UsdPreviewSurface\"\n"
      << "                color3f inputs:diffuseColor.connect = <" << mat << "/Texture.outputs:rgb>\n"
      << "                float inputs:metallic = 0\n";
    if (alpha_mode != "OPAQUE") o << "                float inputs:opacity.connect = <" << mat << "/Texture.outputs:a>\n";
    if (alpha_mode == "MASK") o << "                float inputs:opacityThreshold = 0.5\n";
    o << "                float inputs:roughness = 1\n"
      << "                token outputs:surface\n            }\n\n"
      << "            def Shader \"Texture\"\n            {\n"
      << "                uniform token info:id = \"UsdUVTexture\"\n"
      << "                asset inputs:file = @./" << file << "@\n"
      << "                token inputs:sourceColorSpace = \"sRGB\"\n"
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

std::string usda_text(const ExportScene& s, UsdMode mode, const std::string& texture_stem) {
    const ExportSkeleton sk = build_export_skeleton(s);
    const std::size_t nj = sk.joint_bone.size();
    const std::vector<std::string> names = mesh_names(s);
    std::vector<std::string> root_taken;
    const std::string root_name = sanitise_identifier(s.name, root_taken);
    const std::string root = "/" + root_name;
    const int nf = loop_frames(s);
    const bool skel = mode == UsdMode::Skel && nj > 0;
    const bool animated = nf > 0;
    // Time codes: frame k of the loop is start_frame + k; timeCodesPerSecond = N / period.
    const double tcps = animated ? nf / s.period : s.fps;

    Out o;
    o.s.reserve(1 << 20);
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

    const std::string looks = root + "/Looks";
    for (std::size_t m = 0; m < s.meshes.size(); ++m) {
        const CardMesh& cm = s.meshes[m];
        const SkinWeights sw = export_weights(s, sk, cm);
        const bool bind = skel && sw.skinned;
        const std::vector<glm::dvec3> rest = rest_points(s, cm);
        const std::size_t nv = rest.size();
        std::vector<std::string> schemas;
        if (bind) schemas.push_back("SkelBindingAPI");
        schemas.push_back("MaterialBindingAPI");
        o << "    def Mesh \"" << names[m] << "\" (\n        prepend apiSchemas = " << quoted_tokens(schemas) << "\n    )\n    {\n";
        o << "        uniform bool doubleSided = 1\n";
        o << "        int[] faceVertexCounts = ";
        o.list(cm.triangles.size(), [&](std::size_t) { o << '3'; }) << "\n";
        o << "        int[] faceVertexIndices = ";
        o.list(cm.triangles.size() * 3, [&](std::size_t i) { o.integer(cm.triangles[i / 3][i % 3]); }) << "\n";
        o << "        rel material:binding = <" << looks << "/" << names[m] << ">\n";
        auto point_list = [&](const std::vector<glm::dvec3>& p) { o.list(p.size(), [&](std::size_t v) { o.vec3f(p[v]); }); };
        // Extent: rest bounds (skinned meshes: UsdSkel computes its own while animating).
        glm::dvec3 lo(1e300), hi(-1e300);
        for (const auto& p : rest) { lo = glm::min(lo, p); hi = glm::max(hi, p); }
        o << "        point3f[] points = ";
        point_list(rest);
        o << "\n";
        if (!skel && animated && sw.skinned) {
            o << "        point3f[] points.timeSamples = {\n";
            std::vector<glm::dvec3> first;
            for (int k = 0; k <= nf; ++k) {
                const std::vector<glm::dvec3> p = k == nf && s.motion.periodic ? first : deformed_points(s, cm, key_time(s, k));
                if (k == 0) first = p;
                for (const auto& q : p) { lo = glm::min(lo, q); hi = glm::max(hi, q); }
                o << "            ";
                o.integer(s.start_frame + k) << ": ";
                point_list(p);
                o << ",\n";
            }
            o << "        }\n";
        }
        o << "        float3[] extent = [";
        o.vec3f(lo) << ", ";
        o.vec3f(hi) << "]\n";
        // UsdUVTexture's st origin is the image's bottom-left: v_usd = 1 - v.
        o << "        texCoord2f[] primvars:st = ";
        o.list(nv, [&](std::size_t v) {
            o << '('; o.numf(cm.vertices[v].uv.x) << ", "; o.numf(1.0 - cm.vertices[v].uv.y) << ')';
        }) << " (\n            interpolation = \"vertex\"\n        )\n";
        if (bind) {
            o << "        matrix4d primvars:skel:geomBindTransform = ";
            o.matrix(glm::dmat4(1.0)) << "\n";
            o << "        int[] primvars:skel:jointIndices = ";
            o.list(nv * 4, [&](std::size_t i) { o.integer(sw.joints[i / 4][i % 4]); })
                << " (\n            elementSize = 4\n            interpolation = \"vertex\"\n        )\n";
            o << "        float[] primvars:skel:jointWeights = ";
            o.list(nv * 4, [&](std::size_t i) { o.numf(sw.weights[i / 4][i % 4]); })
                << " (\n            elementSize = 4\n            interpolation = \"vertex\"\n        )\n";
            if (animated) o << "        rel skel:animationSource = <" << anim_path << ">\n";
            o << "        rel skel:skeleton = <" << skel_path << ">\n";
        }
        o << "        uniform token subdivisionScheme = \"none\"\n    }\n\n";
    }

    o << "    def Scope \"Looks\"\n    {\n";
    std::vector<bool> done(s.layers.size(), false);
    for (std::size_t m = 0; m < s.meshes.size(); ++m) {
        const int l = s.meshes[m].layer;
        write_material(o, looks, names[m], texture_stem + "_" + names[m] + ".png", alpha_mode_for(s.layers[l]));
        done[l] = true;
    }
    o << "    }\n}\n";
    return std::move(o.s);
}

Status write_usda(const ExportScene& scene, const std::string& path, UsdMode mode) {
    if (Status st = validate_scene(scene); !st) return st;
    const fs::path p(path);
    if (p.extension() != ".usda") return Error{path, "", "USD output must end in .usda", 2};
    const std::string stem = p.stem().string();
    const std::vector<std::string> names = mesh_names(scene);
    for (std::size_t m = 0; m < scene.meshes.size(); ++m) {
        Result<std::vector<unsigned char>> png = encode_png(scene.layers[scene.meshes[m].layer]);
        if (!png) return png.error();
        const fs::path tex = p.parent_path() / (stem + "_" + names[m] + ".png");
        if (Status st = write_file_atomic(tex.string(), std::string_view(reinterpret_cast<const char*>(png->data()), png->size())); !st)
            return st;
    }
    return write_file_atomic(path, usda_text(scene, mode, stem));
}

}  // namespace dyntex
