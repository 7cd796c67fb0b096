#include "dyntex/render/render_key.hpp"

#include <complex>
#include <string>
#include <type_traits>
#include <vector>

#include <OpenImageIO/hash.h>

namespace dyntex::render {

namespace {

// Chained XXH64: each piece is hashed with the key so far as its seed. Scalars are added by
// value and strings and arrays with their length first, so no two different inputs run together.
class Key {
public:
    void bytes(const void* p, std::size_t n) { h_ = OIIO::xxhash::XXH64(p, n, h_); }
    template <class T>
    void value(const T& v) {
        static_assert(std::is_trivially_copyable_v<T>);
        bytes(&v, sizeof v);
    }
    void text(const std::string& s) {
        value(s.size());
        bytes(s.data(), s.size());
    }
    template <class T>
    void array(const std::vector<T>& v) {
        static_assert(std::is_trivially_copyable_v<T>);
        value(v.size());
        bytes(v.data(), v.size() * sizeof(T));
    }
    [[nodiscard]] std::uint64_t get() const { return h_; }

private:
    std::uint64_t h_ = 0x64796e746578ull;  // "dyntex"
};

}  // namespace

std::uint64_t input_key(const RigData& rig, const LayerStack& stack, const CardSet& cards, const RenderOptions& o) {
    Key k;
    k.value(o.fps);
    k.value(o.layer_images);
    k.value(o.motion_vectors);
    k.value(o.shutter_angle_deg);
    k.value(o.blur_samples);
    k.value(o.scale);
    k.value(o.overscan);
    // Only with a shutter, so the keys of sharp renders stay what they were: the offset, and the
    // blur's method (2: the mean of whole frames, each composited, since 2026-12-22; before, the
    // composite of each layer's mean made other pixels, so its plates are rendered again).
    if (o.shutter_angle_deg > 0) {
        k.value(o.shutter_offset);
        k.value(2);
    }
    // Only with ID mattes, so the keys of renders without them stay what they were.
    if (o.id_matte_ranks > 0) {
        k.value(o.id_matte_ranks);
        for (float id : o.layer_ids) k.value(id);
    }
    k.value(stack.canvas_width);
    k.value(stack.canvas_height);
    k.text(stack.working_space);
    k.value(stack.layers.size());
    for (const Layer& l : stack.layers) {
        k.value(l.visible);
        if (!l.visible) continue;
        k.text(l.name);
        k.text(l.group_path);
        k.value(l.x);
        k.value(l.y);
        k.value(l.opacity);
        k.value(l.blend);
        k.value(l.clip_base);
        k.value(l.image.width);
        k.value(l.image.height);
        k.array(l.image.pixels);
    }
    k.value(stack.groups.size());
    for (const LayerGroup& g : stack.groups) {
        k.value(g.first);
        k.value(g.last);
        k.value(g.opacity);
        k.value(g.isolated);
        k.value(g.blend);
    }
    k.value(cards.meshes.size());
    for (const CardMesh& m : cards.meshes) {
        k.value(m.layer);
        k.array(m.vertices);
        k.array(m.triangles);
    }
    k.value(rig.nodes.size());
    for (const Node& n : rig.nodes) {
        k.value(n.pos);
        k.value(n.fixed);
    }
    k.value(rig.bones.size());
    for (const Bone& b : rig.bones) {
        k.value(b.from);
        k.value(b.to);
    }
    return k.get();
}

std::uint64_t motion_key(const Motion& m) {
    // Values, not bits: -0 and +0 move nothing differently, and the motion file's packed integers
    // read a -0 back as +0. dyntex's own bake holds no -0 (its quantised coefficients are made
    // +0), but a motion from another producer may, and then the plates rendered from it in memory
    // must carry the key a `render` of its written file computes, for --skip-existing to keep
    // them. Hashed as +0; the bytes hashed are those of before wherever no -0 occurs, so other
    // keys are unchanged.
    auto plus_zero = [](double v) { return v == 0.0 ? 0.0 : v; };
    thread_local std::vector<std::complex<double>> harmonics;
    thread_local std::vector<double> samples;
    Key k;
    k.value(m.period);
    k.value(m.periodic);
    k.value(m.channels.size());
    for (const Channel& c : m.channels) {
        k.value(c.kind);
        k.value(c.index);
        k.value(c.parent);
        k.value(plus_zero(c.mean));
        harmonics.assign(c.harmonics.begin(), c.harmonics.end());
        for (auto& h : harmonics) h = {plus_zero(h.real()), plus_zero(h.imag())};
        k.array(harmonics);
        k.value(plus_zero(c.t0));
        k.value(c.dt);
        samples.assign(c.samples.begin(), c.samples.end());
        for (double& v : samples) v = plus_zero(v);
        k.array(samples);
    }
    return k.get();
}

}  // namespace dyntex::render
