// Grass and bamboo: every stroke is drawn along exactly the rig's node polyline, so the rig
// needs no fitting (each bone's endpoints lie on its own layer's opaque pixels).
#include <algorithm>
#include <cmath>
#include <numbers>

#include <glm/common.hpp>
#include <glm/geometric.hpp>

#include "dyntex/plant/branches.hpp"

#include "art.hpp"

namespace dyntex::examples {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kMinRadius = 1.6;  // px: thin tips still cover the pixel under their end node

/// Direction of angle `a` from straight up, positive toward +x (image y is down).
glm::dvec2 dir_from_up(double a) { return {std::sin(a), -std::cos(a)}; }

std::vector<StrokePoint> stroke_along(const RigData& rig, const std::vector<int>& nodes, const std::vector<double>& radii) {
    std::vector<StrokePoint> pts;
    for (std::size_t i = 0; i < nodes.size(); ++i) pts.push_back({rig.nodes[static_cast<std::size_t>(nodes[i])].pos, radii[i]});
    return pts;
}

PlantGroup group(const std::string& name, double f0, double tau0, double a0) {
    PlantGroup g;
    g.name = name;
    g.f0_hz = f0;
    g.tau0_s = tau0;
    g.A0 = a0;
    return g;
}

/// The group's representative: its LONGEST branch, as the modal solver splits the skeleton
/// into branches. Under the paper's rule (one E/rho per group, eq. 10) a branch of length L sways
/// ~ (L / l_rep)^3 A0 relative to its length, so naming the longest makes A0 the group's largest
/// sway: what an artist means by "this much and no more". The median branch would let the
/// longest ones swing through tens of degrees.
void pick_representatives(RigData& rig) {
    RigData built = rig;
    (void)build_topology(built);  // the generator's rigs are trees by construction
    const std::vector<Branch> branches = extract_branches(built);
    for (std::size_t g = 0; g < rig.groups.size(); ++g) {
        const Branch* longest = nullptr;
        for (const Branch& br : branches)
            if (br.group == static_cast<int>(g) && (!longest || br.length_px > longest->length_px)) longest = &br;
        if (longest) rig.groups[g].representative_bone = longest->bones.front();
    }
}

bool inside(const glm::dvec2& p, int w, int h, double margin) {
    return p.x >= margin && p.y >= margin && p.x <= w - margin && p.y <= h - margin;
}

}  // namespace

Example make_grass() {
    Example ex;
    ex.name = "grass";
    ex.width = 1280;
    ex.height = 720;
    ex.ground_y = 680;
    ex.pixels_per_metre = 1000;  // blades 0.3-0.55 m tall
    ex.description = "eleven grass blades (50 bones) on two layers in front of a soft sky";
    RigData& rig = ex.rig;
    rig.layer_names = {"grass_back", "grass_front"};
    rig.groups = {group("blade", 1.2, 1.5, 0.08)};

    Raster bg(ex.width, ex.height);
    bg.background({0.62, 0.76, 0.90}, {0.86, 0.90, 0.84}, {0.50, 0.44, 0.30}, {0.36, 0.30, 0.20}, static_cast<int>(ex.ground_y));
    Raster back(ex.width, ex.height), front(ex.width, ex.height);

    Rng rng(20240501);
    const int blades = 11;
    for (int i = 0; i < blades; ++i) {
        const int nb = i % 2 == 0 ? 5 : 4;
        const bool is_back = i % 2 == 1;
        const double x0 = 110 + i * (1060.0 / (blades - 1)) + rng.uniform(-30, 30);
        const double height = rng.uniform(300, 540) * (is_back ? 0.85 : 1.0);
        const double lean = rng.uniform(-0.28, 0.28);
        const double curve = (lean >= 0 ? 1 : -1) * rng.uniform(0.04, 0.14);
        const double r_base = rng.uniform(8, 13);
        std::vector<double> w(static_cast<std::size_t>(nb));
        double wsum = 0;
        for (int k = 0; k < nb; ++k) wsum += (w[static_cast<std::size_t>(k)] = 1.15 - 0.1 * k);
        std::vector<int> nodes{add_node(rig, "b" + std::to_string(i) + "_0", {x0, ex.ground_y}, true)};
        std::vector<double> radii{r_base};
        double s = 0;
        for (int k = 0; k < nb; ++k) {
            const double len = height * w[static_cast<std::size_t>(k)] / wsum;
            const glm::dvec2 p = rig.nodes[static_cast<std::size_t>(nodes.back())].pos + len * dir_from_up(lean + curve * (k + 0.5));
            s += len / height;
            const int n = add_node(rig, "b" + std::to_string(i) + "_" + std::to_string(k + 1), p);
            add_bone(rig, "blade" + std::to_string(i) + "_" + std::to_string(k), nodes.back(), n, 0, is_back ? 0 : 1);
            nodes.push_back(n);
            radii.push_back(std::max(kMinRadius, r_base * (1 - 0.85 * std::pow(s, 1.4))));
        }
        radii.back() = kMinRadius;
        StrokeStyle st;
        const double v = rng.uniform(-0.05, 0.05);
        if (is_back) {
            st.start = {0.12 + v, 0.27 + v, 0.12};
            st.end = {0.36 + v, 0.52 + v, 0.22};
        } else {
            st.start = {0.17 + v, 0.38 + v, 0.09};
            st.end = {0.56 + v, 0.73 + v, 0.24};
        }
        st.highlight = 0.12;
        (is_back ? back : front).stroke(stroke_along(rig, nodes, radii), st);
    }
    pick_representatives(rig);
    ex.layers = {bg.to_layer("background"), back.to_layer("grass_back"), front.to_layer("grass_front")};
    return ex;
}

Example make_bamboo() {
    Example ex;
    ex.name = "bamboo";
    ex.width = 1920;
    ex.height = 1080;
    ex.ground_y = 1040;
    ex.pixels_per_metre = 120;  // culms 7-8 m tall
    ex.description = "a grove of seven bamboo culms with branches opening at the culm nodes and leaves on the branches";
    RigData& rig = ex.rig;
    rig.groups = {group("culm", 0.5, 3.0, 0.03), group("branch", 1.5, 2.0, 0.06), group("leaf", 3.0, 1.0, 0.1)};

    Raster bg(ex.width, ex.height);
    bg.background({0.70, 0.80, 0.88}, {0.90, 0.91, 0.84}, {0.46, 0.42, 0.30}, {0.34, 0.30, 0.22}, static_cast<int>(ex.ground_y));
    Raster culm_l(ex.width, ex.height);
    // Branches that cross, and leaves that overlap, go on different layers (branch_1, ...,
    // leaf_1, ...: each stroke on the lowest layer of its kind where it touches no stroke from
    // another node), as the method asks of its input (method.md 5.1): each layer's region map then
    // gives every painted pixel to the part that painted it, and a part uncovers the whole part
    // behind it when they move apart. (Parts crossing in one flat layer tear: the paint under the
    // front one does not exist; `dyntex rig` reports such crossings.)
    struct Placed {
        std::vector<StrokePoint> outline;
        int base;                 // the rig node it grows from
        glm::dvec2 lo, hi;        // its box, half-widths included
    };
    struct Split {
        std::vector<std::vector<Placed>> sets;
        std::vector<Raster> layers;
    };
    Split branches, leaves;
    auto segment_distance = [](glm::dvec2 p, glm::dvec2 q, glm::dvec2 u, glm::dvec2 v) {
        auto point_seg = [](glm::dvec2 x, glm::dvec2 a, glm::dvec2 b) {
            const glm::dvec2 ab = b - a;
            const double t = std::clamp(glm::dot(x - a, ab) / std::max(1e-12, glm::dot(ab, ab)), 0.0, 1.0);
            return glm::length(x - (a + t * ab));
        };
        // Segments that cross are at distance 0; otherwise the nearest endpoint-to-segment distance.
        auto cross = [](glm::dvec2 a, glm::dvec2 b, glm::dvec2 c) { return (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x); };
        if (cross(p, q, u) * cross(p, q, v) < 0 && cross(u, v, p) * cross(u, v, q) < 0) return 0.0;
        return std::min({point_seg(p, u, v), point_seg(q, u, v), point_seg(u, p, q), point_seg(v, p, q)});
    };
    // Two strokes (centreline points with half-widths) come within 1 px of each other (the
    // anti-aliased rim): piece by piece, each piece as wide as its wider end.
    auto touch = [&](const Placed& p, const Placed& q) {
        if (p.hi.x + 1 < q.lo.x || q.hi.x + 1 < p.lo.x || p.hi.y + 1 < q.lo.y || q.hi.y + 1 < p.lo.y) return false;
        for (std::size_t i = 0; i + 1 < p.outline.size(); ++i)
            for (std::size_t j = 0; j + 1 < q.outline.size(); ++j) {
                const double reach = std::max(p.outline[i].r, p.outline[i + 1].r) + std::max(q.outline[j].r, q.outline[j + 1].r) + 1.0;
                if (segment_distance(p.outline[i].p, p.outline[i + 1].p, q.outline[j].p, q.outline[j + 1].p) < reach) return true;
            }
        return false;
    };
    // The layer (of `split`) a stroke from node `base` goes on. Strokes from one node may share a
    // layer: they hinge on that node together (regions.hpp).
    auto layer_for = [&](Split& split, const std::vector<StrokePoint>& outline, int base) {
        Placed me{outline, base, outline.front().p, outline.front().p};
        for (const StrokePoint& q : outline) {
            me.lo = glm::min(me.lo, q.p - q.r);
            me.hi = glm::max(me.hi, q.p + q.r);
        }
        std::size_t k = 0;
        for (; k < split.sets.size(); ++k) {
            bool clear = true;
            for (const Placed& o : split.sets[k])
                if (o.base != base && touch(me, o)) {
                    clear = false;
                    break;
                }
            if (clear) break;
        }
        if (k == split.sets.size()) {
            split.sets.emplace_back();
            split.layers.emplace_back(ex.width, ex.height);
        }
        split.sets[k].push_back(std::move(me));
        return k;
    };
    // Bone layer indices are fixed once the layers are counted: culm 0, then the branch layers,
    // then the leaf layers. Meanwhile a branch bone holds kBranchLayer + k, a leaf bone kLeafLayer + k.
    constexpr int kBranchLayer = 1000, kLeafLayer = 2000;

    Rng rng(19990808);
    const int culms = 7;
    for (int c = 0; c < culms; ++c) {
        const std::string cn = std::to_string(c);
        const int nb = rng.integer(12, 14);
        const double x0 = 330 + c * (1260.0 / (culms - 1)) + rng.uniform(-40, 40);
        const double height = rng.uniform(820, 960);
        const double lean = rng.uniform(-0.06, 0.06);
        const double curve = (lean >= 0 ? 1 : -1) * rng.uniform(0.0, 0.012);
        const double r_base = rng.uniform(11, 15);
        double wsum = 0;
        std::vector<double> w(static_cast<std::size_t>(nb));
        for (int k = 0; k < nb; ++k) wsum += (w[static_cast<std::size_t>(k)] = 0.6 + 0.6 * std::sin(kPi * (k + 0.5) / nb));
        std::vector<int> nodes{add_node(rig, "c" + cn + "_0", {x0, ex.ground_y}, true)};
        std::vector<double> radii{r_base};
        std::vector<double> angle;  // direction of each culm bone
        double s = 0;
        for (int k = 0; k < nb; ++k) {
            const double len = height * w[static_cast<std::size_t>(k)] / wsum;
            angle.push_back(lean + curve * (k + 0.5));
            const glm::dvec2 p = rig.nodes[static_cast<std::size_t>(nodes.back())].pos + len * dir_from_up(angle.back());
            s += len / height;
            const int n = add_node(rig, "c" + cn + "_" + std::to_string(k + 1), p);
            add_bone(rig, "culm" + cn + "_" + std::to_string(k), nodes.back(), n, 0, 0);
            nodes.push_back(n);
            radii.push_back(std::max(kMinRadius, r_base * (1 - 0.6 * s)));
        }
        StrokeStyle cs;
        const double v = rng.uniform(-0.05, 0.05);
        cs.start = {0.40 + v, 0.54 + v, 0.20};
        cs.end = {0.58 + v, 0.66 + v, 0.30};
        cs.ring_px = 3.0;
        cs.ring_darken = 0.25;
        cs.highlight = 0.15;
        culm_l.stroke(stroke_along(rig, nodes, radii), cs);

        // Branches open at the upper culm nodes, alternating sides.
        const int k_first = nb / 3 + 1;
        for (int k = k_first; k < nb; ++k) {
            const int count = rng.uniform() < 0.5 ? 2 : 1;
            for (int bi = 0; bi < count; ++bi) {
                const std::string bn = cn + "_" + std::to_string(k) + "_" + std::to_string(bi);
                const double side = ((k + bi) % 2 == 0) ? 1.0 : -1.0;
                const int nbb = rng.integer(3, 4);
                const double length = rng.uniform(110, 220) * (1 - 0.35 * (k - k_first) / std::max(1, nb - k_first));
                double a = angle[static_cast<std::size_t>(k - 1)] + side * rng.uniform(0.7, 1.1);
                std::vector<int> bnodes{nodes[static_cast<std::size_t>(k)]};
                std::vector<double> bangle;
                std::vector<int> branch_bones;  // their layer is known once the whole stroke is
                for (int j = 0; j < nbb; ++j) {
                    const glm::dvec2 p = rig.nodes[static_cast<std::size_t>(bnodes.back())].pos + (length / nbb) * dir_from_up(a);
                    if (!inside(p, ex.width, ex.height, 60)) break;
                    const int n = add_node(rig, "n" + bn + "_" + std::to_string(j + 1), p);
                    branch_bones.push_back(add_bone(rig, "branch" + bn + "_" + std::to_string(j), bnodes.back(), n, 1, kBranchLayer));
                    bnodes.push_back(n);
                    bangle.push_back(a);
                    a += side * rng.uniform(0.12, 0.25);  // droops outward and down
                }
                if (bnodes.size() < 2) continue;
                std::vector<double> br;
                for (std::size_t j = 0; j < bnodes.size(); ++j) br.push_back(3.4 - (3.4 - kMinRadius) * static_cast<double>(j) / static_cast<double>(bnodes.size() - 1));
                StrokeStyle bs;
                bs.start = {0.40 + v, 0.50 + v, 0.22};
                bs.end = {0.50 + v, 0.58 + v, 0.27};
                bs.edge_darken = 0.2;
                const std::vector<StrokePoint> branch_stroke = stroke_along(rig, bnodes, br);
                const std::size_t bl = layer_for(branches, branch_stroke, bnodes[0]);
                for (int b : branch_bones) rig.bones[static_cast<std::size_t>(b)].layer = kBranchLayer + static_cast<int>(bl);
                branches.layers[bl].stroke(branch_stroke, bs);

                // Leaves: one each side at the inner branch nodes, three at the tip.
                for (std::size_t j = 1; j < bnodes.size(); ++j) {
                    const bool tip = j + 1 == bnodes.size();
                    const int nl = tip ? 3 : 2;
                    for (int li = 0; li < nl; ++li) {
                        const double ls = tip ? (li - 1.0) : (li == 0 ? -1.0 : 1.0);
                        double la = bangle[j - 1] + ls * rng.uniform(0.45, 1.0);
                        la += 0.35 * (kPi * (la > 0 ? 1 : -1) - la) * rng.uniform(0.3, 1.0);  // hang toward down
                        const double ll = rng.uniform(45, 80);
                        const glm::dvec2 base = rig.nodes[static_cast<std::size_t>(bnodes[j])].pos;
                        const glm::dvec2 tipp = base + ll * dir_from_up(la);
                        if (!inside(tipp, ex.width, ex.height, 8)) continue;
                        const std::string ln = bn + "_" + std::to_string(j) + "_" + std::to_string(li);
                        const int n = add_node(rig, "l" + ln, tipp);
                        // The leaf blade along the bone: widest a third of the way out.
                        const glm::dvec2 p0 = rig.nodes[static_cast<std::size_t>(bnodes[j])].pos, p1 = rig.nodes[static_cast<std::size_t>(n)].pos;
                        const double wmax = rng.uniform(4.5, 7.5);
                        std::vector<StrokePoint> lp;
                        for (double t : {0.0, 0.1, 0.25, 0.4, 0.6, 0.8, 1.0}) {
                            const double prof = std::pow(std::sin(kPi * std::pow(t, 0.75)), 0.7);
                            lp.push_back({p0 + t * (p1 - p0), std::max(kMinRadius, wmax * prof)});
                        }
                        const std::size_t layer = layer_for(leaves, lp, bnodes[j]);
                        add_bone(rig, "leaf" + ln, bnodes[j], n, 2, kLeafLayer + static_cast<int>(layer));
                        StrokeStyle lsy;
                        const double g = rng.uniform(-0.06, 0.06), y = rng.uniform(0.0, 0.08);
                        lsy.start = {0.16 + y, 0.36 + g, 0.10};
                        lsy.end = {0.34 + y, 0.58 + g, 0.18};
                        lsy.edge_darken = 0.3;
                        lsy.highlight = 0.1;
                        leaves.layers[layer].stroke(lp, lsy);
                    }
                }
            }
        }
    }
    pick_representatives(rig);
    rig.layer_names = {"culm"};
    ex.layers = {bg.to_layer("background"), culm_l.to_layer("culm")};
    for (const auto& [split, kind] : {std::pair<const Split*, const char*>{&branches, "branch"}, {&leaves, "leaf"}})
        for (std::size_t k = 0; k < split->layers.size(); ++k) {
            rig.layer_names.push_back(std::string(kind) + "_" + std::to_string(k + 1));
            ex.layers.push_back(split->layers[k].to_layer(rig.layer_names.back()));
        }
    const int n_branch = static_cast<int>(branches.layers.size());
    for (Bone& b : rig.bones) {
        if (b.layer >= kLeafLayer) b.layer = 1 + n_branch + (b.layer - kLeafLayer);
        else if (b.layer >= kBranchLayer) b.layer = 1 + (b.layer - kBranchLayer);
    }
    return ex;
}

}  // namespace dyntex::examples
