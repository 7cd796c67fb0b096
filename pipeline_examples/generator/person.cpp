// A standing figure 1.7 m tall seen from its left side, facing +x: one layer per body part,
// named like its bone (formats.md), each bone with a user-style "rect" region.
#include <cmath>

#include <glm/geometric.hpp>

#include "art.hpp"

namespace dyntex::examples {
namespace {

struct Part {
    std::string bone;
    Raster raster;
};

glm::dvec2 along(const glm::dvec2& a, const glm::dvec2& b, double t) { return a + t * (b - a); }

/// A stroke with a dark rim 1.6 px wide, so that overlapping parts of one colour stay apart.
void outlined(Raster& r, std::vector<StrokePoint> pts, const StrokeStyle& st) {
    StrokeStyle rim = st;
    rim.start = scale(st.start, 0.45);
    rim.end = scale(st.end, 0.45);
    rim.edge_darken = 0;
    std::vector<StrokePoint> wide = pts;
    for (StrokePoint& p : wide) p.r += 1.6;
    r.stroke(wide, rim);
    r.stroke(pts, st);
}

}  // namespace

Example make_person() {
    Example ex;
    ex.name = "person";
    ex.width = 1280;
    ex.height = 720;
    ex.ground_y = 680;
    const double height_m = 1.7;
    ex.pixels_per_metre = 360;  // 1.7 m = 612 px
    ex.dynamics = "walk";
    ex.description = "a standing person, 1.7 m tall, seen from the left side, one layer per body part";
    const double H = height_m * ex.pixels_per_metre;
    const double g = ex.ground_y;
    RigData& rig = ex.rig;
    rig.groups.resize(1);
    rig.groups[0].name = "body";

    // Joint heights as fractions of stature (Winter, Biomechanics of Human Movement, fig. 4.1).
    const double xa = 600;  // ankle of the left (near) leg
    const int hip = add_node(rig, "hip", {xa - 6, g - 0.530 * H});
    const int neck = add_node(rig, "neck", {xa + 2, g - 0.818 * H});
    const int head_top = add_node(rig, "head_top", {xa + 10, g - H});
    const int elbow_l = add_node(rig, "elbow_l", {xa - 8, g - 0.630 * H});
    const int wrist_l = add_node(rig, "wrist_l", {xa + 6, g - 0.485 * H});
    const int elbow_r = add_node(rig, "elbow_r", {xa - 20, g - 0.632 * H});
    const int wrist_r = add_node(rig, "wrist_r", {xa - 14, g - 0.487 * H});
    const int knee_l = add_node(rig, "knee_l", {xa + 4, g - 0.285 * H});
    const int ankle_l = add_node(rig, "ankle_l", {xa, g - 0.039 * H});
    const int toe_l = add_node(rig, "toe_l", {xa + 0.115 * H, g - 9});
    const int knee_r = add_node(rig, "knee_r", {xa - 14, g - 0.285 * H});
    const int ankle_r = add_node(rig, "ankle_r", {xa - 20, g - 0.039 * H});
    const int toe_r = add_node(rig, "toe_r", {xa - 20 + 0.115 * H, g - 9});

    std::vector<std::string> order = {"upper_arm_r", "forearm_r", "thigh_r", "shank_r", "foot_r", "torso",
                                      "head", "thigh_l", "shank_l", "foot_l", "upper_arm_l", "forearm_l"};
    rig.layer_names = order;
    auto layer_of = [&](const std::string& n) {
        for (std::size_t i = 0; i < order.size(); ++i)
            if (order[i] == n) return static_cast<int>(i);
        return -1;
    };
    auto bone = [&](const std::string& n, int from, int to, double half_width, double ext_start, double ext_end) {
        const int b = add_bone(rig, n, from, to, 0, layer_of(n));
        rig.bones[static_cast<std::size_t>(b)].rect = RectRegion{half_width, ext_start, ext_end};
    };
    auto P = [&](int n) { return rig.nodes[static_cast<std::size_t>(n)].pos; };

    // Bones in formats.md order; rects cover each part's pixels with some overlap at the joints.
    bone("torso", hip, neck, 56, 52, 34);
    bone("head", neck, head_top, 52, 20, 10);  // extend_start 20: reaches the neck stub at the layer's bottom
    bone("upper_arm_l", neck, elbow_l, 26, 26, 20);
    bone("forearm_l", elbow_l, wrist_l, 20, 18, 44);
    bone("upper_arm_r", neck, elbow_r, 26, 26, 20);
    bone("forearm_r", elbow_r, wrist_r, 20, 18, 44);
    bone("thigh_l", hip, knee_l, 40, 38, 28);
    bone("shank_l", knee_l, ankle_l, 28, 26, 20);
    bone("foot_l", ankle_l, toe_l, 30, 38, 14);
    bone("thigh_r", hip, knee_r, 40, 38, 28);
    bone("shank_r", knee_r, ankle_r, 28, 26, 20);
    bone("foot_r", ankle_r, toe_r, 30, 38, 14);

    const Rgb skin{0.86, 0.66, 0.52}, shirt{0.72, 0.30, 0.24}, sleeve{0.80, 0.38, 0.30}, trousers{0.22, 0.28, 0.42}, shoe{0.16, 0.12, 0.10},
        hair{0.22, 0.15, 0.10};
    auto style = [](const Rgb& a, const Rgb& b, double edge) {
        StrokeStyle s;
        s.start = a;
        s.end = b;
        s.edge_darken = edge;
        return s;
    };
    std::vector<Raster> parts(order.size(), Raster(ex.width, ex.height));
    auto R = [&](const std::string& n) -> Raster& { return parts[static_cast<std::size_t>(layer_of(n))]; };

    for (const char* side : {"_l", "_r"}) {
        const bool near = std::string(side) == "_l";
        const double k = near ? 1.0 : 0.78;  // the far limbs are in shadow
        const int elbow = near ? elbow_l : elbow_r, wrist = near ? wrist_l : wrist_r;
        const int knee = near ? knee_l : knee_r, ankle = near ? ankle_l : ankle_r, toe = near ? toe_l : toe_r;
        const std::string s(side);
        outlined(R("upper_arm" + s), {{P(neck), 21}, {P(elbow), 15}}, style(scale(sleeve, k), scale(sleeve, 0.92 * k), 0.3));
        const glm::dvec2 fdir = glm::normalize(P(wrist) - P(elbow));
        Raster& fa = R("forearm" + s);
        outlined(fa, {{P(elbow), 15}, {along(P(elbow), P(wrist), 0.8), 13}}, style(scale(sleeve, 0.92 * k), scale(sleeve, 0.88 * k), 0.3));
        outlined(fa, {{along(P(elbow), P(wrist), 0.78), 10}, {P(wrist), 10}, {P(wrist) + 26.0 * fdir, 9}},
                  style(scale(skin, k), scale(skin, 0.95 * k), 0.25));
        outlined(R("thigh" + s), {{P(hip), 34}, {along(P(hip), P(knee), 0.5), 30}, {P(knee), 23}},
                              style(scale(trousers, k), scale(trousers, 0.95 * k), 0.3));
        outlined(R("shank" + s), {{P(knee), 23}, {along(P(knee), P(ankle), 0.35), 22}, {P(ankle), 14}},
                              style(scale(trousers, 0.95 * k), scale(trousers, 0.9 * k), 0.3));
        Raster& ft = R("foot" + s);
        outlined(ft, {{P(ankle) + glm::dvec2(-16, 10), 14}, {P(ankle) + glm::dvec2(12, 8), 14}, {P(toe), 9}},
                  style(scale(shoe, k), scale(shoe, 1.1 * k), 0.2));
        outlined(ft, {{P(ankle), 15}, {P(ankle) + glm::dvec2(4, 8), 14}}, style(scale(shoe, k), scale(shoe, k), 0.2));
    }
    // Torso: pelvis, waist, chest, shoulders along hip -> neck.
    outlined(R("torso"), {{P(hip), 46}, {along(P(hip), P(neck), 0.3), 40}, {along(P(hip), P(neck), 0.7), 45}, {P(neck), 30}},
                      style(scale(shirt, 0.95), shirt, 0.3));
    // Head: neck column, then the skull with hair behind, an ear, an eye, a nose (facing +x).
    Raster& hd = R("head");
    const glm::dvec2 up = glm::normalize(P(head_top) - P(neck));
    const glm::dvec2 fwd(-up.y, up.x);  // 90 degrees clockwise of up on screen: toward +x
    const glm::dvec2 c = P(head_top) - 40.0 * up;
    outlined(hd, {{P(neck), 17}, {along(P(neck), P(head_top), 0.45), 16}}, style(scale(skin, 0.9), skin, 0.3));
    outlined(hd, {{c - 6.0 * fwd - 2.0 * up, 41}, {c - 8.0 * fwd - 6.0 * up, 40}}, style(hair, scale(hair, 1.2), 0.2));
    outlined(hd, {{c + 5.0 * fwd - 4.0 * up, 37}, {c + 9.0 * fwd - 16.0 * up, 32}}, style(skin, scale(skin, 0.95), 0.2));
    outlined(hd, {{c - 2.0 * fwd - 4.0 * up, 8}, {c - 1.0 * fwd - 10.0 * up, 7}}, style(scale(skin, 0.8), scale(skin, 0.8), 0.2));
    outlined(hd, {{c + 38.0 * fwd - 2.0 * up, 6}, {c + 44.0 * fwd - 12.0 * up, 5}}, style(skin, skin, 0.3));
    outlined(hd, {{c + 24.0 * fwd + 6.0 * up, 2.6}, {c + 25.0 * fwd + 6.0 * up, 2.4}}, style({0.1, 0.08, 0.07}, {0.1, 0.08, 0.07}, 0));

    Raster bg(ex.width, ex.height);
    bg.background({0.74, 0.80, 0.86}, {0.92, 0.92, 0.88}, {0.56, 0.54, 0.50}, {0.44, 0.42, 0.40}, static_cast<int>(ex.ground_y));
    ex.layers.push_back(bg.to_layer("background"));
    for (std::size_t i = 0; i < order.size(); ++i) ex.layers.push_back(parts[i].to_layer(order[i]));
    return ex;
}

}  // namespace dyntex::examples
