// Automatic skeletons by thinning (method.md 6; the paper's future work).
#include "dyntex/rig/auto_skeleton.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <functional>
#include <numeric>

#include "dyntex/rig/opaque_masks.hpp"
#include "geometry.hpp"

namespace dyntex {

namespace {

std::string lower(std::string s) {
    for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return s;
}
bool has(const std::string& s, std::initializer_list<const char*> words) {
    for (const char* w : words)
        if (s.find(w) != std::string::npos) return true;
    return false;
}

/// A padded binary image (one pixel of background all round) of a layer's cropped mask.
struct Grid {
    int w = 0, h = 0;     // padded size
    int ox = 0, oy = 0;   // image px of grid (1,1)
    std::vector<std::uint8_t> v;
    std::uint8_t& at(int i) { return v[static_cast<std::size_t>(i)]; }
};

// Neighbour offsets P2..P9 of Zhang-Suen: N, NE, E, SE, S, SW, W, NW.
std::array<int, 8> ring(int w) { return {-w, -w + 1, 1, w + 1, w, w - 1, -1, -w - 1}; }

/// Zhang-Suen thinning (Zhang & Suen 1984) on the foreground list, in place.
void thin(Grid& g, std::vector<int>& fg) {
    const auto nb = ring(g.w);
    std::vector<int> del;
    for (bool changed = true; changed;) {
        changed = false;
        for (int pass = 0; pass < 2; ++pass) {
            del.clear();
            for (int i : fg) {
                std::array<int, 8> p{};
                int b = 0;
                for (int k = 0; k < 8; ++k) { p[k] = g.v[static_cast<std::size_t>(i + nb[k])] ? 1 : 0; b += p[k]; }
                if (b < 2 || b > 6) continue;
                int a = 0;
                for (int k = 0; k < 8; ++k) a += (!p[k] && p[(k + 1) % 8]) ? 1 : 0;
                if (a != 1) continue;
                // p[0]=P2 N, p[2]=P4 E, p[4]=P6 S, p[6]=P8 W
                if (pass == 0 ? (p[0] * p[2] * p[4] == 0 && p[2] * p[4] * p[6] == 0)
                              : (p[0] * p[2] * p[6] == 0 && p[0] * p[4] * p[6] == 0))
                    del.push_back(i);
            }
            if (del.empty()) continue;
            changed = true;
            for (int i : del) g.at(i) = 0;
            fg.erase(std::remove_if(fg.begin(), fg.end(), [&](int i) { return !g.v[static_cast<std::size_t>(i)]; }), fg.end());
        }
    }
    // Zhang-Suen leaves 4-connected staircase corners (a pixel with N and E set): drop them so
    // every line pixel has exactly two 8-neighbours and only true forks count as junctions.
    for (int i : fg) {
        auto s = [&](int k) { return g.v[static_cast<std::size_t>(i + nb[k])] != 0; };
        const bool n = s(0), e = s(2), so = s(4), wv = s(6), ne = s(1), se = s(3), sw = s(5), nw = s(7);
        if ((n && e && !so && !wv && !sw) || (e && so && !n && !wv && !nw) || (so && wv && !n && !e && !ne) ||
            (wv && n && !so && !e && !se))
            g.at(i) = 0;
    }
    fg.erase(std::remove_if(fg.begin(), fg.end(), [&](int i) { return !g.v[static_cast<std::size_t>(i)]; }), fg.end());
}

struct GNode {
    glm::dvec2 pos{0, 0};  // canvas px
    std::vector<int> edges;
    bool alive = true;
};
struct GEdge {
    int a = -1, b = -1;
    std::vector<glm::dvec2> pts;  // canvas px polyline from a's position to b's position
    bool alive = true;
    double length() const {
        double l = 0;
        for (std::size_t i = 1; i < pts.size(); ++i) l += glm::length(pts[i] - pts[i - 1]);
        return l;
    }
};

struct SkelGraph {
    std::vector<GNode> nodes;
    std::vector<GEdge> edges;
    int degree(int n) const {
        int d = 0;
        for (int e : nodes[n].edges) d += edges[e].alive ? 1 : 0;
        return d;
    }
    int other(int e, int n) const { return edges[e].a == n ? edges[e].b : edges[e].a; }
};

/// Pixel graph of a thinned grid: end points and junction clusters become nodes, the
/// one-pixel chains between them edges.
SkelGraph build_graph(const Grid& g, const std::vector<int>& fg, glm::dvec2 canvas_of_grid00) {
    const auto nb = ring(g.w);
    auto centre = [&](int i) { return canvas_of_grid00 + glm::dvec2(i % g.w + 0.5, i / g.w + 0.5); };
    std::vector<int> node_of(g.v.size(), -1);
    std::vector<std::uint8_t> deg(g.v.size(), 0), seen(g.v.size(), 0);
    for (int i : fg) {
        int d = 0;
        for (int k = 0; k < 8; ++k) d += g.v[static_cast<std::size_t>(i + nb[k])] ? 1 : 0;
        deg[static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(d);
    }
    SkelGraph G;
    std::vector<std::vector<int>> node_pixels;
    for (int i : fg) {
        const int d = deg[static_cast<std::size_t>(i)];
        if (node_of[static_cast<std::size_t>(i)] >= 0 || d == 2) continue;
        // A node: an end point, an isolated pixel, or a cluster of touching junction pixels.
        const int id = static_cast<int>(G.nodes.size());
        std::vector<int> px{i};
        node_of[static_cast<std::size_t>(i)] = id;
        if (d >= 3)
            for (std::size_t k = 0; k < px.size(); ++k)
                for (int o : nb) {
                    const int j = px[k] + o;
                    if (g.v[static_cast<std::size_t>(j)] && deg[static_cast<std::size_t>(j)] >= 3 && node_of[static_cast<std::size_t>(j)] < 0) {
                        node_of[static_cast<std::size_t>(j)] = id;
                        px.push_back(j);
                    }
                }
        glm::dvec2 c(0, 0);
        for (int j : px) c += centre(j);
        G.nodes.push_back({c / static_cast<double>(px.size()), {}, true});
        node_pixels.push_back(std::move(px));
    }
    auto add_edge = [&](int a, int b, std::vector<glm::dvec2> pts) {
        const int id = static_cast<int>(G.edges.size());
        G.edges.push_back({a, b, std::move(pts), true});
        G.nodes[a].edges.push_back(id);
        if (b != a) G.nodes[b].edges.push_back(id);
    };
    auto trace = [&](int start_node, int from_px, int cur) {
        std::vector<glm::dvec2> pts{G.nodes[start_node].pos};
        int prev = from_px;
        for (;;) {
            seen[static_cast<std::size_t>(cur)] = 1;
            pts.push_back(centre(cur));
            int next = -1, end_node = -1;
            for (int o : nb) {
                const int j = cur + o;
                if (j == prev || !g.v[static_cast<std::size_t>(j)]) continue;
                if (node_of[static_cast<std::size_t>(j)] >= 0) {
                    if (node_of[static_cast<std::size_t>(j)] == start_node && pts.size() <= 2) continue;
                    end_node = node_of[static_cast<std::size_t>(j)];
                } else if (!seen[static_cast<std::size_t>(j)]) {
                    next = j;
                }
            }
            if (end_node >= 0) { pts.push_back(G.nodes[end_node].pos); add_edge(start_node, end_node, std::move(pts)); return; }
            if (next < 0) return;  // ran into an already traced chain (cannot happen on clean skeletons)
            prev = cur;
            cur = next;
        }
    };
    for (std::size_t n = 0; n < node_pixels.size(); ++n)
        for (int p : node_pixels[n])
            for (int o : nb) {
                const int j = p + o;
                if (!g.v[static_cast<std::size_t>(j)]) continue;
                const int on = node_of[static_cast<std::size_t>(j)];
                if (on >= 0) {
                    // Two nodes touching directly: one short edge, added once.
                    if (on > static_cast<int>(n)) {
                        bool dup = false;
                        for (int e : G.nodes[n].edges) dup |= G.other(e, static_cast<int>(n)) == on;
                        if (!dup) add_edge(static_cast<int>(n), on, {G.nodes[n].pos, G.nodes[on].pos});
                    }
                } else if (!seen[static_cast<std::size_t>(j)]) {
                    trace(static_cast<int>(n), p, j);
                }
            }
    // Closed rings with no node on them: open them at their first pixel.
    for (int i : fg) {
        if (seen[static_cast<std::size_t>(i)] || node_of[static_cast<std::size_t>(i)] >= 0) continue;
        const int id = static_cast<int>(G.nodes.size());
        G.nodes.push_back({centre(i), {}, true});
        node_of[static_cast<std::size_t>(i)] = id;
        seen[static_cast<std::size_t>(i)] = 1;
        for (int o : nb) {
            const int j = i + o;
            if (g.v[static_cast<std::size_t>(j)] && !seen[static_cast<std::size_t>(j)]) { trace(id, i, j); break; }
        }
    }
    return G;
}

/// Removes end branches shorter than spur_px hanging off a junction, then merges the chains
/// through nodes left with two edges.
void prune(SkelGraph& G, double spur_px) {
    for (int round = 0; round < 3; ++round) {
        bool changed = false;
        for (std::size_t e = 0; e < G.edges.size(); ++e) {
            GEdge& E = G.edges[e];
            if (!E.alive || E.a == E.b) continue;
            const int da = G.degree(E.a), db = G.degree(E.b);
            int leaf = -1;
            if (da == 1 && db >= 3) leaf = E.a;
            else if (db == 1 && da >= 3) leaf = E.b;
            if (leaf < 0 || E.length() >= spur_px) continue;
            E.alive = false;
            G.nodes[leaf].alive = false;
            changed = true;
        }
        // Merge through degree-2 nodes.
        for (std::size_t n = 0; n < G.nodes.size(); ++n) {
            if (!G.nodes[n].alive || G.degree(static_cast<int>(n)) != 2) continue;
            std::array<int, 2> es{-1, -1};
            int k = 0;
            for (int e : G.nodes[n].edges) if (G.edges[e].alive) es[k++] = e;
            if (es[0] == es[1] || G.edges[es[0]].a == G.edges[es[0]].b) continue;
            const int ni = static_cast<int>(n);
            std::vector<glm::dvec2> p0 = G.edges[es[0]].pts, p1 = G.edges[es[1]].pts;
            const int a = G.other(es[0], ni), b = G.other(es[1], ni);
            if (a == b) continue;  // keep the node of a two-edge cycle
            if (G.edges[es[0]].b != ni) std::reverse(p0.begin(), p0.end());  // a ... n
            if (G.edges[es[1]].a != ni) std::reverse(p1.begin(), p1.end());  // n ... b
            p0.insert(p0.end(), p1.begin() + 1, p1.end());
            G.edges[es[0]].alive = G.edges[es[1]].alive = false;
            G.nodes[n].alive = false;
            const int id = static_cast<int>(G.edges.size());
            G.edges.push_back({a, b, std::move(p0), true});
            G.nodes[a].edges.push_back(id);
            G.nodes[b].edges.push_back(id);
            changed = true;
        }
        if (!changed) break;
    }
}

/// Extends each end point along its chain's last few px until the mask ends: thinning stops
/// about half a stroke width short of a tip.
void extend_tips(SkelGraph& G, const std::vector<std::uint8_t>& mask, int w, int h, glm::dvec2 off) {
    for (std::size_t n = 0; n < G.nodes.size(); ++n) {
        if (!G.nodes[n].alive || G.degree(static_cast<int>(n)) != 1) continue;
        int e = -1;
        for (int k : G.nodes[n].edges) if (G.edges[k].alive) e = k;
        GEdge& E = G.edges[e];
        if (E.a == E.b) continue;
        const bool at_b = E.b == static_cast<int>(n);
        if (at_b) std::reverse(E.pts.begin(), E.pts.end());  // pts[0] is the end point now
        const glm::dvec2 tip = E.pts[0];
        glm::dvec2 back = E.pts.back();
        double acc = 0;
        for (std::size_t i = 1; i < E.pts.size(); ++i) {
            acc += glm::length(E.pts[i] - E.pts[i - 1]);
            if (acc >= 6) { back = E.pts[i]; break; }
        }
        if (glm::length(tip - back) > 0.5) {
            const glm::dvec2 d = glm::normalize(tip - back);
            double last = 0;
            for (double s = 1; s < 64; s += 1) {
                const glm::dvec2 q = tip + s * d - off;
                const int x = static_cast<int>(std::floor(q.x)), y = static_cast<int>(std::floor(q.y));
                if (x < 0 || y < 0 || x >= w || y >= h || !mask[static_cast<std::size_t>(y) * w + x]) break;
                last = s;
            }
            if (last > 0) {
                const glm::dvec2 nt = tip + (last + 0.5) * d;
                E.pts.insert(E.pts.begin(), nt);
                G.nodes[n].pos = nt;
            }
        }
        if (at_b) std::reverse(E.pts.begin(), E.pts.end());
    }
}

/// Points at arc lengths k*L/n (k = 1..n) along a polyline.
std::vector<glm::dvec2> resample(const std::vector<glm::dvec2>& pts, int n) {
    std::vector<double> cum(pts.size(), 0);
    for (std::size_t i = 1; i < pts.size(); ++i) cum[i] = cum[i - 1] + glm::length(pts[i] - pts[i - 1]);
    const double L = cum.back();
    std::vector<glm::dvec2> out;
    std::size_t j = 1;
    for (int k = 1; k <= n; ++k) {
        const double s = L * k / n;
        if (k == n) { out.push_back(pts.back()); break; }
        while (j + 1 < pts.size() && cum[j] < s) ++j;
        const double seg = cum[j] - cum[j - 1];
        const double f = seg > 0 ? (s - cum[j - 1]) / seg : 0;
        out.push_back(pts[j - 1] + f * (pts[j] - pts[j - 1]));
    }
    return out;
}

}  // namespace

PlantGroup guess_plant_group(const std::string& layer_name) {
    const std::string n = lower(layer_name);
    PlantGroup g;
    g.name = layer_name;
    // Stiff stems sway slowly and little; leaves flutter fast (method.md 3.2: f0, tau0, A0).
    if (has(n, {"trunk", "culm", "stem", "stalk", "cane", "bole"})) { g.f0_hz = 0.8; g.tau0_s = 2.5; g.A0 = 0.05; }
    else if (has(n, {"branch", "twig", "bough", "limb"})) { g.f0_hz = 1.5; g.tau0_s = 1.5; g.A0 = 0.08; }
    else if (has(n, {"leaf", "leaves", "foliage", "needle", "frond", "canopy"})) { g.f0_hz = 3.0; g.tau0_s = 0.8; g.A0 = 0.15; }
    else if (has(n, {"grass", "blade", "reed", "weed", "sedge", "wheat", "straw"})) { g.f0_hz = 1.2; g.tau0_s = 1.5; g.A0 = 0.12; }
    else if (has(n, {"flower", "petal", "bloom", "blossom"})) { g.f0_hz = 2.0; g.tau0_s = 1.0; g.A0 = 0.10; }
    else { g.f0_hz = 1.0; g.tau0_s = 2.0; g.A0 = 0.08; }
    g.modes = 4;
    return g;
}

namespace {
// layer_is_background() given the layer's opaque pixel count.
bool background_by(const Layer& layer, const LayerStack& stack, long opaque, std::string* reason) {
    auto why = [&](const std::string& r) { if (reason) *reason = r; return true; };
    const std::string n = lower(layer.name);
    if (!layer.visible) return why("hidden layer");
    if (has(n, {"background", "backdrop", "sky"}) || n == "bg" || n.rfind("bg_", 0) == 0 || n.rfind("bg ", 0) == 0 ||
        n == "paper" || n == "canvas")
        return why("background layer (by its name): kept still");
    if (opaque == 0) return why("no opaque pixels");
    if (opaque < 16) return why("fewer than 16 opaque pixels");
    const double canvas = static_cast<double>(std::max(1, stack.canvas_width)) * std::max(1, stack.canvas_height);
    if (static_cast<double>(opaque) >= 0.9 * canvas) return why("opaque over 90% of the canvas: treated as a still backdrop");
    if (reason) reason->clear();
    return false;
}
}  // namespace

bool layer_is_background(const Layer& layer, const LayerStack& stack, double alpha_threshold, std::string* reason) {
    return background_by(layer, stack, rig_detail::count_opaque(layer.image, static_cast<float>(alpha_threshold)), reason);
}

Result<RigData> auto_skeleton(const LayerStack& stack, const AutoSkeletonOptions& opt,
                              std::vector<AutoSkeletonLayerReport>* report) {
    return auto_skeleton(stack, opaque_masks(stack, opt.alpha_threshold), opt, report);
}

Result<RigData> auto_skeleton(const LayerStack& stack, const OpaqueMasks& masks, const AutoSkeletonOptions& opt,
                              std::vector<AutoSkeletonLayerReport>* report) {
    if (Status st = masks_match(masks, stack); !st) return st.error();
    RigData rig;
    if (report) report->assign(stack.layers.size(), {});
    const double blen = std::max(opt.bone_length_px, 2.0);
    std::vector<int> layer_nodes_begin;  // per rigged layer: [begin, end) of its rig nodes
    int prev_rigged_first = -1, prev_rigged_last = -1;  // node range of the closest lower rigged layer
    // Ground: the shot's line, else the lowest opaque row of all layers that may be rigged (the
    // foot of the painting; a layer's own lowest row would root its lowest leaf on the ground).
    double ground = opt.ground_y_px;
    if (ground < 0) {
        for (std::size_t li = 0; li < stack.layers.size(); ++li) {
            const Layer& L = stack.layers[li];
            const LayerMask& lm = masks.layers[li];
            if (background_by(L, stack, lm.opaque, nullptr)) continue;
            for (int y = L.image.height - 1; y >= 0; --y)
                if (lm.row_hi[static_cast<std::size_t>(y)] >= 0) { ground = std::max(ground, static_cast<double>(L.y + y + 1)); break; }
        }
    }
    for (std::size_t li = 0; li < stack.layers.size(); ++li) {
        const auto t0 = std::chrono::steady_clock::now();
        const Layer& L = stack.layers[li];
        AutoSkeletonLayerReport rep;
        rep.layer = L.name;
        std::string reason;
        const bool listed = std::find(opt.skip_layers.begin(), opt.skip_layers.end(), L.name) != opt.skip_layers.end();
        const LayerMask& lm = masks.layers[li];
        // A clipping mask moves with its base (build_cards draws it on the base's cards), so a
        // skeleton of its own, thinned from a shape inside the base, would only make it drift off.
        const bool clipped = L.clip_base >= 0 && static_cast<std::size_t>(L.clip_base) < stack.layers.size();
        if (clipped) reason = "clipped to '" + stack.layers[static_cast<std::size_t>(L.clip_base)].name + "': moves with it";
        if (listed || clipped || background_by(L, stack, lm.opaque, &reason)) {
            rep.skipped_because = listed ? "skipped on request" : reason;
            if (report) (*report)[li] = rep;
            continue;
        }
        const int w = L.image.width, h = L.image.height;
        const std::vector<std::uint8_t>& mask = lm.mask;
        int x0 = w, y0 = h, x1 = -1, y1 = -1;
        for (int y = 0; y < h; ++y) {
            const int lo = lm.row_lo[static_cast<std::size_t>(y)], hi = lm.row_hi[static_cast<std::size_t>(y)];
            if (hi < 0) continue;
            x0 = std::min(x0, lo);
            x1 = std::max(x1, hi);
            y0 = std::min(y0, y);
            y1 = std::max(y1, y);
        }
        Grid g;
        g.w = x1 - x0 + 3;
        g.h = y1 - y0 + 3;
        g.ox = x0;
        g.oy = y0;
        g.v.assign(static_cast<std::size_t>(g.w) * g.h, 0);
        std::vector<int> fg;
        for (int y = y0; y <= y1; ++y)
            for (int x = x0; x <= x1; ++x)
                if (mask[static_cast<std::size_t>(y) * w + x]) {
                    const int i = (y - y0 + 1) * g.w + (x - x0 + 1);
                    g.at(i) = 1;
                    fg.push_back(i);
                }
        thin(g, fg);
        const bool child_kind = has(lower(L.name), {"leaf", "leaves", "foliage", "needle", "branch", "twig", "flower",
                                                   "petal", "blossom", "fruit"});
        const glm::dvec2 off(L.x, L.y);
        SkelGraph G = build_graph(g, fg, off + glm::dvec2(x0 - 1, y0 - 1));
        prune(G, opt.spur_px);
        extend_tips(G, mask, w, h, off);

        // Components (union-find over live edges).
        std::vector<int> comp(G.nodes.size());
        std::iota(comp.begin(), comp.end(), 0);
        std::function<int(int)> find = [&](int a) { return comp[a] == a ? a : comp[a] = find(comp[a]); };
        for (const GEdge& E : G.edges)
            if (E.alive) comp[find(E.a)] = find(E.b);
        const double tol = std::max(opt.ground_tolerance_px, 0.0);

        const int layer_index = static_cast<int>(rig.layer_names.size());
        const int group_index = static_cast<int>(rig.groups.size());
        const int first_node = static_cast<int>(rig.nodes.size());
        int bone_counter = 0, node_counter = 0;
        auto new_node = [&](glm::dvec2 p, bool fixed) {
            rig.nodes.push_back({L.name + "_n" + std::to_string(node_counter++), p, fixed});
            return static_cast<int>(rig.nodes.size()) - 1;
        };
        auto new_bone = [&](int from, int to) {
            Bone b;
            b.name = L.name + "_" + std::to_string(bone_counter++);
            b.from = from;
            b.to = to;
            b.group = group_index;
            b.layer = layer_index;
            rig.bones.push_back(b);
        };
        // A chain of bones of about blen along pts, from rig node `from`; returns its end node.
        auto chain = [&](int from, const std::vector<glm::dvec2>& pts, int end_node) {
            double len = 0;
            for (std::size_t i = 1; i < pts.size(); ++i) len += glm::length(pts[i] - pts[i - 1]);
            const int n = std::max(1, static_cast<int>(std::lround(len / blen)));
            const auto q = resample(pts, n);
            int cur = from;
            for (int k = 0; k < n; ++k) {
                const int nx = (k == n - 1 && end_node >= 0) ? end_node : new_node(q[static_cast<std::size_t>(k)], false);
                new_bone(cur, nx);
                cur = nx;
            }
            return cur;
        };

        std::vector<int> rig_node(G.nodes.size(), -1);
        std::vector<std::uint8_t> edge_done(G.edges.size(), 0), comp_done(G.nodes.size(), 0);
        for (std::size_t start = 0; start < G.nodes.size(); ++start) {
            if (!G.nodes[start].alive || comp_done[find(static_cast<int>(start))]) continue;
            const int c = find(static_cast<int>(start));
            comp_done[c] = 1;
            std::vector<int> members;
            for (std::size_t n = 0; n < G.nodes.size(); ++n)
                if (G.nodes[n].alive && find(static_cast<int>(n)) == c) members.push_back(static_cast<int>(n));
            bool has_edge = false;
            for (int n : members) has_edge |= G.degree(n) > 0;
            // Root: a user root in reach, else the lowest end touching the ground, else hang from
            // the closest lower rigged layer, else the lowest end.
            int root = -1, attach_to = -1;
            bool fixed = true;
            for (const glm::dvec2& ur : opt.user_roots) {
                double bd = std::max(blen, 2 * tol);
                for (int n : members) {
                    const double d = glm::length(G.nodes[n].pos - ur);
                    if (d < bd) { bd = d; root = n; }
                }
                if (root >= 0) break;
            }
            if (root < 0) {
                double by = -std::numeric_limits<double>::infinity();
                for (int n : members) {
                    if (G.degree(n) > 1) continue;
                    const double y = G.nodes[n].pos.y;
                    const bool touches = opt.ground_y_px >= 0 ? y >= ground - tol : std::abs(y - ground) <= tol;
                    if (touches && y > by) { by = y; root = n; }
                }
            }
            if (root < 0 && prev_rigged_first >= 0) {
                // Hang from the closest lower layer when near it, or when the layer is a child
                // kind by name (leaf, branch, flower) however far.
                double bd = std::numeric_limits<double>::infinity();
                int r = -1, at = -1;
                for (int n : members)
                    for (int pn = prev_rigged_first; pn < prev_rigged_last; ++pn) {
                        const double d = glm::length(G.nodes[n].pos - rig.nodes[pn].pos);
                        if (d < bd) { bd = d; r = n; at = pn; }
                    }
                if (child_kind || bd <= 2 * blen) { root = r; attach_to = at; fixed = false; }
            }
            if (root < 0) {
                double by = -std::numeric_limits<double>::infinity();
                for (int n : members)
                    if (G.degree(n) <= 1 && G.nodes[n].pos.y > by) { by = G.nodes[n].pos.y; root = n; }
                if (root < 0) root = members.front();
            }
            if (!has_edge && attach_to < 0) continue;  // a dot with nothing to hang from
            ++rep.components;
            if (attach_to >= 0) {
                ++rep.attached;
                if (glm::length(G.nodes[root].pos - rig.nodes[attach_to].pos) < 1.0) {
                    rig_node[root] = attach_to;
                } else {
                    rig_node[root] = new_node(G.nodes[root].pos, false);
                    new_bone(attach_to, rig_node[root]);
                }
            } else {
                rig_node[root] = new_node(G.nodes[root].pos, fixed);
            }
            // Breadth-first from the root: tree edges become chains of bones; an edge closing a
            // cycle is cut at its middle into two dangling chains (a forest needs no cycles).
            std::vector<int> queue{root};
            for (std::size_t qi = 0; qi < queue.size(); ++qi) {
                const int u = queue[qi];
                for (int e : G.nodes[u].edges) {
                    GEdge& E = G.edges[e];
                    if (!E.alive || edge_done[e]) continue;
                    edge_done[e] = 1;
                    std::vector<glm::dvec2> pts = E.pts;
                    if (E.a != u) std::reverse(pts.begin(), pts.end());
                    pts.front() = rig.nodes[rig_node[u]].pos;
                    const int v = G.other(e, u);
                    if (rig_node[v] < 0) {
                        rig_node[v] = chain(rig_node[u], pts, -1);
                        queue.push_back(v);
                    } else {
                        std::size_t mid = pts.size() / 2;
                        std::vector<glm::dvec2> h0(pts.begin(), pts.begin() + static_cast<long>(mid) + 1);
                        std::vector<glm::dvec2> h1(pts.begin() + static_cast<long>(mid), pts.end());
                        std::reverse(h1.begin(), h1.end());
                        h1.front() = rig.nodes[rig_node[v]].pos;
                        if (h0.size() >= 2 && glm::length(h0.back() - h0.front()) > 1) chain(rig_node[u], h0, -1);
                        if (h1.size() >= 2 && glm::length(h1.back() - h1.front()) > 1) chain(rig_node[v], h1, -1);
                    }
                }
            }
        }
        for (std::size_t n = 0; n < G.nodes.size(); ++n)
            if (G.nodes[n].alive && G.degree(static_cast<int>(n)) >= 3) ++rep.junctions;
        if (bone_counter == 0) {
            rig.nodes.resize(static_cast<std::size_t>(first_node));
            rep.skipped_because = "no stroke long enough to carry a bone";
        } else {
            rig.layer_names.push_back(L.name);
            rig.groups.push_back(guess_plant_group(L.name));
            rep.rigged = true;
            rep.bones = bone_counter;
            prev_rigged_first = first_node;
            prev_rigged_last = static_cast<int>(rig.nodes.size());
            std::vector<std::uint8_t> starts(rig.nodes.size(), 0);
            for (const Bone& b : rig.bones) starts[static_cast<std::size_t>(b.from)] = 1;
            for (std::size_t b = rig.bones.size() - static_cast<std::size_t>(bone_counter); b < rig.bones.size(); ++b)
                rep.branches += starts[static_cast<std::size_t>(rig.bones[b].to)] ? 0 : 1;
        }
        rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        if (report) (*report)[li] = rep;
    }
    (void)layer_nodes_begin;
    if (rig.bones.empty()) return Error{"", "", "no layer could be rigged automatically (every layer was skipped or too small)", 1};
    const std::string err = build_topology(rig);
    if (!err.empty()) return Error{"", "automatic rig", err, 1};
    return rig;
}

}  // namespace dyntex
