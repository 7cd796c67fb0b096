// Rig benchmark (issue 5, "Speed"): automatic skeleton + regions for a bamboo-sized painting
// (~1000 bones) in under 0.5 s, the regions alone under 10 ms, on one core. Synthetic bamboo
// drawn here (culms, branches, leaves on three layers over a background) so the figure does not
// depend on the example art. Prints JSON.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

#include <glm/geometric.hpp>

#include "dyntex/rig/auto_skeleton.hpp"
#include "dyntex/rig/regions.hpp"

using namespace dyntex;

namespace {

struct Stroke { glm::dvec2 a, b; double r; };

void draw(Layer& L, const Stroke& s) {
    const int x0 = std::max(0, int(std::min(s.a.x, s.b.x) - s.r - 1)), x1 = std::min(L.image.width - 1, int(std::max(s.a.x, s.b.x) + s.r + 1));
    const int y0 = std::max(0, int(std::min(s.a.y, s.b.y) - s.r - 1)), y1 = std::min(L.image.height - 1, int(std::max(s.a.y, s.b.y) + s.r + 1));
    const glm::dvec2 ab = s.b - s.a;
    for (int y = y0; y <= y1; ++y)
        for (int x = x0; x <= x1; ++x) {
            const glm::dvec2 p(x + 0.5, y + 0.5);
            const double t = std::clamp(glm::dot(p - s.a, ab) / glm::dot(ab, ab), 0.0, 1.0);
            if (glm::length(p - (s.a + t * ab)) < s.r) {
                float* px = L.image.at(x, y);
                px[0] = 0.2f; px[1] = 0.5f; px[2] = 0.1f; px[3] = 1.0f;
            }
        }
}

Layer blank(const char* name, int w, int h) {
    Layer L;
    L.name = name;
    L.image.width = w;
    L.image.height = h;
    L.image.pixels.assign(static_cast<std::size_t>(w) * h * 4, 0.0f);
    return L;
}

LayerStack bamboo() {
    const int W = 1920, H = 1080;
    LayerStack st;
    st.canvas_width = W;
    st.canvas_height = H;
    Layer bg = blank("background", W, H), culm = blank("culm", W, H), branch = blank("branch", W, H), leaf = blank("leaf", W, H);
    for (auto& p : bg.image.pixels) p = 1.0f;
    for (int c = 0; c < 8; ++c) {
        const double x = 180 + 220 * c, lean = (c % 3 - 1) * 40.0;
        const glm::dvec2 base(x, 1040), top(x + lean, 90);
        draw(culm, {base, top, 7});
        for (int k = 0; k < 10; ++k) {
            const double f = 0.25 + 0.07 * k;
            const glm::dvec2 j = base + f * (top - base);
            const double side = (k % 2) ? 1 : -1;
            const glm::dvec2 tip = j + glm::dvec2(side * 90, -45);
            draw(branch, {j, tip, 2.5});
            for (int l = 0; l < 3; ++l) {
                const glm::dvec2 s = j + (0.45 + 0.25 * l) * (tip - j) + glm::dvec2(0, 6);
                draw(leaf, {s, s + glm::dvec2(side * 20, 38 - 12 * l), 4});
            }
        }
    }
    st.layers = {bg, culm, branch, leaf};
    return st;
}

template <class F>
double best_of(int n, F&& f) {
    double best = 1e30;
    for (int i = 0; i < n; ++i) {
        const auto t0 = std::chrono::steady_clock::now();
        f();
        best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    }
    return best;
}

}  // namespace

int main() {
    const LayerStack st = bamboo();
    AutoSkeletonOptions ao;
    RegionOptions ro;
    RigData rig;
    const double t_skel = best_of(5, [&] { rig = auto_skeleton(st, ao).value(); });
    std::vector<RegionMap> maps;
    std::vector<LayerRegionReport> rep;
    const double t_reg = best_of(5, [&] { maps = compute_regions(rig, st, ro, &rep).value(); });
    CardSet cards;
    const double t_cards = best_of(5, [&] { cards = build_cards(rig, st, ro, maps).value(); });
    long opaque = 0, covered = 0, verts = 0, tris = 0;
    for (const auto& r : rep) { opaque += r.opaque_pixels; covered += r.covered_pixels; }
    for (const auto& m : cards.meshes) { verts += static_cast<long>(m.vertices.size()); tris += static_cast<long>(m.triangles.size()); }
    std::printf("{\n  \"bench\": \"rig\",\n  \"input\": \"synthetic bamboo 1920x1080, 4 layers\",\n");
    std::printf("  \"bones\": %zu,\n  \"nodes\": %zu,\n", rig.bones.size(), rig.nodes.size());
    std::printf("  \"auto_skeleton_s\": %.5f,\n  \"regions_s\": %.5f,\n  \"skeleton_plus_regions_s\": %.5f,\n", t_skel, t_reg, t_skel + t_reg);
    std::printf("  \"card_meshes_s\": %.5f,\n  \"card_vertices\": %ld,\n  \"card_triangles\": %ld,\n", t_cards, verts, tris);
    std::printf("  \"coverage\": %.6f,\n  \"targets\": {\"skeleton_plus_regions_s\": 0.5, \"regions_s\": 0.010}\n}\n",
                opaque ? double(covered) / double(opaque) : 1.0);
    return 0;
}
