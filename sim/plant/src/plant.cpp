#include "dyntex/plant/plant.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <complex>
#include <kissfft/kissfft.hh>
#include <numbers>
#include <thread>

#include <glm/geometric.hpp>

#include "dyntex/plant/modal_beam.hpp"
#include "dyntex/plant/periodic.hpp"
#include "dyntex/wind/wind_field.hpp"

namespace dyntex {

namespace {

using cpx = std::complex<double>;
constexpr double kTwoPi = 2.0 * std::numbers::pi;
/// Superposition integrates on a grid this many times finer than the loop's samples, with the
/// force between samples the band-limited interpolant (as the wind itself is), so that the
/// piecewise-linear force of the exact stepper matches the spectral solution to ~1e-5.
constexpr int kSuperpositionRefine = 16;
/// First quantisation step delta (px) per px of error bound; measured on the bundled bamboo
/// (0.05 error_px lands at ~0.75 of the bound there, the procedural test clump at ~0.85);
/// shrunk by 0.7 until the bound holds (each retry is one more verification pass).
constexpr double kQuantumPerErrorPx = 0.05;

template <class F>
void parallel_for(int n, int threads, F&& f) {
    int t = threads > 0 ? threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    t = std::min(t, n);
    if (t <= 1) {
        for (int i = 0; i < n; ++i) f(i);
        return;
    }
    std::atomic<int> next{0};
    std::vector<std::thread> pool;
    for (int k = 0; k < t; ++k)
        pool.emplace_back([&] {
            for (int i = next++; i < n; i = next++) f(i);
        });
    for (auto& th : pool) th.join();
}

glm::dvec2 r90(glm::dvec2 v) { return {-v.y, v.x}; }  // +90 deg in image axes: +x -> +y

// Unnormalised forward DFT of real series; inverse of Hermitian half spectra (k = 0..n/2). The
// pair forms do two real series in one complex transform: z = x + i y, X_k = (Z_k + conj Z_{n-k})/2,
// Y_k = (Z_k - conj Z_{n-k})/(2i); and back, IDFT(X + i Y) = x + i y.
struct Fft {
    explicit Fft(std::size_t n) : n_(n), fwd_(n, false), inv_(n, true) {}
    void forward(const double* x, std::vector<cpx>& out) const {
        std::vector<cpx> in(x, x + n_);
        out.resize(n_);
        fwd_.transform(in.data(), out.data());
    }
    // Half spectra (n/2 + 1 each) of x and y (y may be null: x alone).
    void forward_pair(const double* x, const double* y, cpx* hx, cpx* hy) const {
        std::vector<cpx> in(n_), out(n_);
        for (std::size_t j = 0; j < n_; ++j) in[j] = cpx(x[j], y ? y[j] : 0.0);
        fwd_.transform(in.data(), out.data());
        for (std::size_t k = 0; k <= n_ / 2; ++k) {
            const cpx a = out[k], b = std::conj(out[(n_ - k) % n_]);
            hx[k] = 0.5 * (a + b);
            if (hy) hy[k] = cpx(0, -0.5) * (a - b);
        }
    }
    // x_j = (1/n) sum_k X_k e^{+i 2 pi j k / n}, X given for k = 0..n/2, conjugate-symmetric.
    void inverse_half(const cpx* half, double* x) const { inverse_pair(half, nullptr, x, nullptr); }
    void inverse_pair(const cpx* hx, const cpx* hy, double* x, double* y) const {
        std::vector<cpx> full(n_), out(n_);
        const std::size_t h = n_ / 2;
        const cpx i1(0, 1);
        for (std::size_t k = 0; k <= h; ++k) full[k] = hx[k] + (hy ? i1 * hy[k] : cpx(0));
        for (std::size_t k = 1; k < n_ - h; ++k) full[n_ - k] = std::conj(hx[k]) + (hy ? i1 * std::conj(hy[k]) : cpx(0));
        inv_.transform(full.data(), out.data());
        const double s = 1.0 / static_cast<double>(n_);
        for (std::size_t j = 0; j < n_; ++j) {
            x[j] = out[j].real() * s;
            if (y) y[j] = out[j].imag() * s;
        }
    }
    std::size_t size() const { return n_; }

private:
    std::size_t n_;
    kissfft<double> fwd_, inv_;
};

// One branch as a modal beam, with the geometry its loads and its children need (metres).
struct BranchModel {
    ModalBeam beam{1, 1, 0, 1};
    int nb = 0, modes = 0;
    glm::dvec2 base{0, 0};            // m, rest clamp position
    std::vector<double> len;          // m per bone
    std::vector<double> g0;           // [r*nb + j] (1/L) int_bone V_r
    std::vector<glm::dvec2> gn;       // per mode: sum_j g0 n_j (load of a base translation)
    std::vector<double> gs;           // per mode: load of a unit base angular acceleration
    std::vector<double> vn, sn;       // [r*(nb+1) + i] V_r and V_r' at the nodes
    std::vector<glm::dvec2> dn;       // [r*(nb+1) + i] world node displacement per unit q_r (m/m)
    double drag = 0;                  // m^2/kg, C_d/(rho A) of the group
};

struct BranchState {
    std::vector<double> q;            // [r*N + j], m
    std::vector<cpx> qs;              // [r*H + k] spectral Q_rk (unnormalised DFT)
    std::vector<cpx> ux, uy, th;      // base displacement / rotation spectra, H each
    std::vector<double> theta_base;   // rad at the N samples
    std::vector<double> qdd;          // [r*NF + j] fine grid (superposition), m/s^2
    std::vector<double> ax, ay, alpha;  // base accelerations on the fine grid
    double peak_sway = 0;             // max_t |v(L, t)| / L
};

// The linear beam's largest tip deflection over the loop as a share of the branch's length
// (both m): past ~0.5 the small-deflection model (method.md 3.1) no longer describes the branch.
double peak_sway(const std::vector<double>& tip, const std::vector<double>& bone_len) {
    double L = 0, peak = 0;
    for (double l : bone_len) L += l;
    for (double v : tip) peak = std::max(peak, std::abs(v));
    return L > 0 ? peak / L : 0.0;
}

std::vector<int> bone_to_branch(const RigData& rig, const std::vector<Branch>& branches) {
    std::vector<int> out(rig.bones.size(), -1);
    for (std::size_t i = 0; i < branches.size(); ++i)
        for (int b : branches[i].bones) out[b] = static_cast<int>(i);
    return out;
}

int next_smooth(int n) {  // smallest m >= n, m even, m = 2^a 3^b 5^c (fast FFT sizes)
    for (int m = std::max(n, 2);; ++m) {
        if (m % 2) continue;
        int r = m;
        for (int p : {2, 3, 5})
            while (r % p == 0) r /= p;
        if (r == 1) return m;
    }
}

Status check_inputs(const RigData& rig, double period_s, double pixels_per_metre) {
    if (!(period_s > 0)) return Error{"", "loop/period", "the loop period must be > 0 s"};
    if (!(pixels_per_metre > 0)) return Error{"", "scale/pixels_per_metre", "pixels_per_metre must be > 0"};
    for (std::size_t b = 0; b < rig.bones.size(); ++b) {
        const Bone& bone = rig.bones[b];
        if (bone.group < 0 || bone.group >= static_cast<int>(rig.groups.size()))
            return Error{"", "/bones/" + std::to_string(b), "bone '" + bone.name + "' has no plant group"};
        if (glm::length(rig.nodes[bone.to].pos - rig.nodes[bone.from].pos) <= 0)
            return Error{"", "/bones/" + std::to_string(b), "bone '" + bone.name + "' has zero length"};
    }
    for (std::size_t g = 0; g < rig.groups.size(); ++g) {
        const PlantGroup& pg = rig.groups[g];
        if (!(pg.f0_hz > 0) || !(pg.tau0_s > 0) || pg.modes < 1 || !(pg.A0 >= 0))
            return Error{"", "/groups/" + std::to_string(g),
                         "group '" + pg.name + "' needs f0 > 0, tau0 > 0, A0 >= 0 and at least one mode"};
    }
    return {};
}

Result<RigData> with_topology(const RigData& rig) {
    RigData r = rig;
    if (r.bone_order.size() != r.bones.size() || r.root_of_node.size() != r.nodes.size()) {
        const std::string err = build_topology(r);
        if (!err.empty()) return Error{"", "rig", err};
    }
    return r;
}

}  // namespace

std::vector<int> channel_references(const RigData& rig, MotionChannels mode) {
    std::vector<int> ref(rig.bones.size(), -1);
    if (mode == MotionChannels::Parent)
        for (std::size_t b = 0; b < ref.size(); ++b) ref[b] = rig.parent_bone[b];
    return ref;
}

long channel_numbers(const Channel& c) {
    const long n = c.is_sampled() ? static_cast<long>(c.samples.size()) + 2 : 1 + 2 * static_cast<long>(c.harmonics.size());
    return n + (c.kind == ChannelKind::BoneLocalAngle ? 1 : 0);
}

double reference_wind_speed(const WindParams& wind) { return wind.mean_speed > 0 ? wind.mean_speed : 1.0; }

int auto_time_samples(const WindParams& wind, double period_s, double fps) {
    const int frames = static_cast<int>(motion_frame_count(period_s, fps, true));
    int kmax = 0;
    if (wind.kind == WindKind::Stochastic) kmax = static_cast<int>(std::ceil(wind.max_frequency_hz * period_s));
    if (wind.kind == WindKind::Harmonic)
        for (const WindHarmonic& h : wind.harmonics) kmax = std::max(kmax, h.k);
    // Drag is quadratic in the wind: harmonics up to 2 kmax, sampled without aliasing.
    return next_smooth(std::max({frames, 4 * kmax + 4, 16}));
}

int representative_branch(const RigData& rig, const std::vector<Branch>& branches, int group) {
    const PlantGroup& pg = rig.groups[static_cast<std::size_t>(group)];
    if (pg.representative_bone && *pg.representative_bone >= 0 && *pg.representative_bone < static_cast<int>(rig.bones.size()))
        if (const int b = bone_to_branch(rig, branches)[static_cast<std::size_t>(*pg.representative_bone)]; b >= 0) return b;
    // Default: the group's longest branch (the first of equal ones). With one EI/(rho A) per
    // group a branch's static sway grows as L^3 (tip q L^4 / 8 EI over L), so A0 on the longest
    // bounds every branch's; on a shorter one (the median, before) a group of mixed lengths, as
    // an automatic rig makes, swayed its long branches many times their length.
    int rep = -1;
    for (std::size_t i = 0; i < branches.size(); ++i)
        if (branches[i].group == group && (rep < 0 || branches[i].length_px > branches[static_cast<std::size_t>(rep)].length_px))
            rep = static_cast<int>(i);
    return rep;
}

std::vector<GroupConstants> group_constants(const RigData& rig, const std::vector<Branch>& branches,
                                            double pixels_per_metre, double reference_speed, double air_density) {
    std::vector<GroupConstants> out(rig.groups.size());
    for (std::size_t g = 0; g < rig.groups.size(); ++g) {
        const PlantGroup& pg = rig.groups[g];
        const int rep = representative_branch(rig, branches, static_cast<int>(g));
        if (rep < 0) continue;
        GroupConstants& gc = out[g];
        gc.representative_branch = rep;
        const double l = branches[rep].length_px / pixels_per_metre;
        gc.representative_length_m = l;
        const double w0 = kTwoPi * pg.f0_hz;
        const double b1 = clamped_free_beta_l(1);
        // (10) EI/(rho A) = (2 pi f0)^2 l^4 / (beta_1 L)^4
        gc.stiffness = w0 * w0 * std::pow(l, 4) / std::pow(b1, 4);
        // (12) c = 2 / (tau0 (2 pi f0)^2): envelope exp(-c w^2 t / 2) is 1/e at tau0
        gc.damping_c = 2.0 / (pg.tau0_s * w0 * w0);
        // (11) static mode-1 tip |V_1(L)| q_1 = 2 K_1 (C_d/(rho A)) (rho_a U^2 / 2) / w0^2 = A0 l
        const ModalBeam beam(l, gc.stiffness, gc.damping_c, 1);
        const double k1 = beam.participation(0, 0, l);
        gc.drag = pg.A0 * l * w0 * w0 / (k1 * air_density * reference_speed * reference_speed);
    }
    return out;
}

Result<std::vector<double>> branch_stiffness(const RigData& rig, const std::vector<Branch>& branches,
                                             const std::vector<GroupConstants>& constants) {
    std::vector<double> out(branches.size(), 0.0);
    const bool measured = rig.bone_width_px.size() == rig.bones.size();
    // Length-weighted mean width (px) of a branch over its bones with a measured width.
    auto mean_width = [&](const Branch& br) {
        double sw = 0, sl = 0;
        for (std::size_t j = 0; j < br.bones.size(); ++j) {
            const double w = rig.bone_width_px[static_cast<std::size_t>(br.bones[j])];
            if (!(w > 0) || !std::isfinite(w)) continue;
            const double l = glm::length(rig.nodes[br.nodes[j + 1]].pos - rig.nodes[br.nodes[j]].pos);
            sw += w * l;
            sl += l;
        }
        return sl > 0 ? sw / sl : 0.0;
    };
    for (std::size_t bi = 0; bi < branches.size(); ++bi) {
        const Branch& br = branches[bi];
        const GroupConstants& gc = constants[static_cast<std::size_t>(br.group)];
        const PlantGroup& pg = rig.groups[static_cast<std::size_t>(br.group)];
        if (!pg.thickness_from_image) {
            out[bi] = gc.stiffness;  // the paper: one EI/(rho A) per group
            continue;
        }
        const std::string where = "/groups/" + std::to_string(br.group) + "/thickness_from_image";
        if (!measured)
            return Error{"", where,
                         "group '" + pg.name + "' asks for thickness from the image but the rig has no measured bone "
                         "widths (" + std::to_string(rig.bone_width_px.size()) + " for " +
                             count(static_cast<long>(rig.bones.size()), "bone", "bones") + "): measure them from the layer stack "
                             "(measure_bone_widths) or turn the option off"};
        const double w = mean_width(br), w_rep = mean_width(branches[static_cast<std::size_t>(gc.representative_branch)]);
        if (!(w > 0) || !(w_rep > 0)) {
            const int bone = !(w > 0) ? br.bones.front() : branches[static_cast<std::size_t>(gc.representative_branch)].bones.front();
            return Error{"", where,
                         "group '" + pg.name + "' asks for thickness from the image but no width was measured along the " +
                             std::string(!(w > 0) ? "branch" : "representative branch") + " starting with bone '" +
                             rig.bones[static_cast<std::size_t>(bone)].name + "' (no opaque pixel across it on its layer)"};
        }
        // method.md 3.2 option: EI/(rho A) ∝ I/A ∝ w^2 (round section), relative to the representative
        const double ratio = w / w_rep;
        out[bi] = gc.stiffness * ratio * ratio;
    }
    return out;
}

Result<PlantLoop> solve_plant_loop(const RigData& rig_in, const std::vector<double>& drag_per_cd, int n_times,
                                   double period_s, double pixels_per_metre, double reference_speed,
                                   double air_density, const PlantOptions& opt) {
    if (Status s = check_inputs(rig_in, period_s, pixels_per_metre); !s) return s.error();
    if (n_times < 4) return Error{"", "solver", "at least 4 time samples per period are needed"};
    if (drag_per_cd.size() != rig_in.bones.size() * static_cast<std::size_t>(n_times))
        return Error{"", "solver", "drag series does not match the rig's bones and the time samples"};
    Result<RigData> rr = with_topology(rig_in);
    if (!rr) return rr.error();
    const RigData& rig = rr.value();

    const std::vector<Branch> branches = extract_branches(rig);
    const std::vector<GroupConstants> gcs =
        group_constants(rig, branches, pixels_per_metre, reference_speed, air_density);
    Result<std::vector<double>> stiff = branch_stiffness(rig, branches, gcs);
    if (!stiff) return stiff.error();
    const auto N = static_cast<std::size_t>(n_times);
    const std::size_t H = N / 2 + 1;
    const bool super = opt.solver == PeriodicSolver::Superposition;
    const std::size_t NF = super ? N * kSuperpositionRefine : N;
    const Fft fft(N), fft_fine(NF);
    auto m_of = [&](int node) { return rig.nodes[node].pos / pixels_per_metre; };

    // Models: geometry and modal integrals per branch (independent of the load).
    std::vector<BranchModel> models(branches.size());
    parallel_for(static_cast<int>(branches.size()), opt.threads, [&](int bi) {
        const Branch& br = branches[bi];
        BranchModel& m = models[bi];
        const GroupConstants& gc = gcs[br.group];
        m.nb = static_cast<int>(br.bones.size());
        m.modes = rig.groups[br.group].modes;
        m.drag = gc.drag;
        m.base = m_of(br.nodes[0]);
        const double L = br.length_px / pixels_per_metre;
        m.beam = ModalBeam(L, (*stiff)[static_cast<std::size_t>(bi)], gc.damping_c, m.modes);
        std::vector<double> x(m.nb + 1, 0.0);
        std::vector<glm::dvec2> nrm(m.nb), dir(m.nb);
        std::vector<double> srel(m.nb);
        for (int j = 0; j < m.nb; ++j) {
            const glm::dvec2 a = m_of(br.nodes[j]), b = m_of(br.nodes[j + 1]);
            const double l = glm::length(b - a);
            m.len.push_back(l);
            x[j + 1] = x[j] + l;
            dir[j] = (b - a) / l;
            nrm[j] = r90(dir[j]);
            srel[j] = glm::dot(a - m.base, dir[j]);
        }
        x[m.nb] = L;  // the sum of the lengths, exactly
        const auto ns = static_cast<std::size_t>(m.nb + 1);
        m.g0.resize(static_cast<std::size_t>(m.modes * m.nb));
        m.gn.assign(m.modes, {0, 0});
        m.gs.assign(m.modes, 0.0);
        m.vn.resize(m.modes * ns);
        m.sn.resize(m.modes * ns);
        m.dn.assign(m.modes * ns, {0, 0});
        for (int r = 0; r < m.modes; ++r) {
            for (int j = 0; j < m.nb; ++j) {
                const double p0 = m.beam.participation(r, x[j], x[j + 1]);
                m.g0[r * m.nb + j] = p0;
                m.gn[r] += p0 * nrm[j];
                // lateral acceleration of a base rotation at distance s along bone j: (srel + s) alpha
                m.gs[r] += p0 * srel[j] + m.beam.moment_participation(r, x[j], x[j + 1]);
            }
            for (std::size_t i = 0; i < ns; ++i) {
                m.vn[r * ns + i] = m.beam.shape(r, x[i]);
                m.sn[r * ns + i] = m.beam.slope(r, x[i]);
            }
            // Bone j turns by (v_{j+1} - v_j)/l_j, moving its end (and everything beyond) by
            // (v_{j+1} - v_j) n_j: node displacement per unit q_r, linearised.
            for (std::size_t i = 1; i < ns; ++i)
                m.dn[r * ns + i] = m.dn[r * ns + i - 1] + (m.vn[r * ns + i] - m.vn[r * ns + i - 1]) * nrm[i - 1];
        }
    });

    // Spectral: every bone's drag spectrum once (pairs of bones in one complex FFT).
    std::vector<cpx> drag_spec;
    std::vector<double> spectral_angles;
    if (!super) {
        const std::size_t nb = rig.bones.size();
        drag_spec.assign(nb * H, 0.0);
        spectral_angles.assign(nb * N, 0.0);
        parallel_for(static_cast<int>((nb + 1) / 2), opt.threads, [&](int pair) {
            const std::size_t b0 = 2 * static_cast<std::size_t>(pair);
            const bool two = b0 + 1 < nb;
            fft.forward_pair(&drag_per_cd[b0 * N], two ? &drag_per_cd[(b0 + 1) * N] : nullptr, &drag_spec[b0 * H],
                             two ? &drag_spec[(b0 + 1) * H] : nullptr);
        });
    }
    std::vector<BranchState> states(branches.size());
    auto solve_branch = [&](int bi) {
        const Branch& br = branches[bi];
        const BranchModel& m = models[bi];
        BranchState& s = states[bi];
        const auto modes = static_cast<std::size_t>(m.modes);
        // Modal drag force per unit mass, eq. (4) projected on the modes: f_r = C_d/(rho A) sum_j K_rj q_j(t)
        // (superposition: in time; spectral: the same sum on the bones' drag spectra, below)
        std::vector<double> f;
        if (super) {
            f.assign(modes * N, 0.0);
            for (std::size_t r = 0; r < modes; ++r)
                for (int j = 0; j < m.nb; ++j) {
                    const double k = m.drag * m.g0[r * m.nb + j];
                    const double* d = &drag_per_cd[static_cast<std::size_t>(br.bones[j]) * N];
                    for (std::size_t t = 0; t < N; ++t) f[r * N + t] += k * d[t];
                }
        }
        // Base motion from the parent at the clamp node (one-way coupling, method.md 3.5).
        if (super) s.theta_base.assign(N, 0.0);  // spectral: the base rotation stays a spectrum (s.th)
        const bool child = br.parent >= 0;
        glm::dvec2 rel{0, 0};
        std::size_t pi = 0, pns = 0;
        if (child) {
            const BranchModel& pm = models[br.parent];
            const BranchState& ps = states[br.parent];
            pi = static_cast<std::size_t>(br.parent_node);
            pns = static_cast<std::size_t>(pm.nb + 1);
            rel = m_of(br.nodes[0]) - pm.base;
            for (std::size_t t = 0; super && t < N; ++t) {
                double th = ps.theta_base[t];
                for (int r = 0; r < pm.modes; ++r) th += pm.sn[r * pns + pi] * ps.q[r * N + t];
                s.theta_base[t] = th;
            }
        }
        if (super) s.q.assign(modes * N, 0.0);
        if (!super) {
            // (a) Spectral: Q_rk = F_rk / (w_r^2 - w_k^2 + i c w_r^2 w_k), harmonic by harmonic.
            s.qs.assign(modes * H, 0.0);
            for (std::size_t r = 0; r < modes; ++r)
                for (int j = 0; j < m.nb; ++j) {
                    const double k = m.drag * m.g0[r * m.nb + j];
                    const cpx* d = &drag_spec[static_cast<std::size_t>(br.bones[j]) * H];
                    for (std::size_t h = 0; h < H; ++h) s.qs[r * H + h] += k * d[h];
                }
            if (N % 2 == 0)  // Nyquist: no well-defined real response
                for (std::size_t r = 0; r < modes; ++r) s.qs[r * H + H - 1] = 0;
            s.ux.assign(H, 0.0);
            s.uy.assign(H, 0.0);
            s.th.assign(H, 0.0);
            if (child) {
                const BranchModel& pm = models[br.parent];
                const BranchState& ps = states[br.parent];
                for (std::size_t k = 0; k < H; ++k) {
                    cpx ux = ps.ux[k] - ps.th[k] * rel.y, uy = ps.uy[k] + ps.th[k] * rel.x, th = ps.th[k];
                    for (int r = 0; r < pm.modes; ++r) {
                        const cpx qk = ps.qs[r * H + k];
                        ux += qk * pm.dn[r * pns + pi].x;
                        uy += qk * pm.dn[r * pns + pi].y;
                        th += qk * pm.sn[r * pns + pi];
                    }
                    s.ux[k] = ux;
                    s.uy[k] = uy;
                    s.th[k] = th;
                }
            }
            double omega[16];  // modes per branch are few; hoisted out of the harmonic loop
            const std::size_t mh = std::min<std::size_t>(modes, 16);
            for (std::size_t r = 0; r < mh; ++r) omega[r] = m.beam.omega(static_cast<int>(r));
            const double damping = m.beam.damping();
            for (std::size_t k = 0; k < H; ++k) {
                const double wk = kTwoPi * static_cast<double>(k) / period_s;
                for (std::size_t r = 0; r < modes; ++r) {
                    cpx F = s.qs[r * H + k];
                    if (child && opt.base_inertia) {
                        // inertial load -rho A a_base on the child, per unit mass, projected
                        const double w2 = -wk * wk;
                        F -= w2 * (s.ux[k] * m.gn[r].x + s.uy[k] * m.gn[r].y + s.th[k] * m.gs[r]);
                    }
                    const double w = r < mh ? omega[r] : m.beam.omega(static_cast<int>(r));
                    s.qs[r * H + k] = F * modal_transfer(w, damping, wk);
                }
            }
            // Length-preserving pose straight from the spectra: bone j's world angle is
            // theta_base(t) + atan(dv_j(t) / l_j), dv_j = sum_r (V_r(x_{j+1}) - V_r(x_j)) q_r; the
            // base rotation and the dv_j are linear in the Q_rk, so only they go back to time.
            const auto ns = static_cast<std::size_t>(m.nb + 1);
            const std::size_t nsig = static_cast<std::size_t>(m.nb) + (child ? 1 : 0);
            std::vector<cpx> sig(nsig * H, 0.0);
            for (int j = 0; j < m.nb; ++j)
                for (std::size_t r = 0; r < modes; ++r) {
                    const double dv = m.vn[r * ns + static_cast<std::size_t>(j) + 1] - m.vn[r * ns + static_cast<std::size_t>(j)];
                    for (std::size_t k = 0; k < H; ++k) sig[static_cast<std::size_t>(j) * H + k] += dv * s.qs[r * H + k];
                }
            if (child) std::copy(s.th.begin(), s.th.end(), sig.begin() + static_cast<long>(static_cast<std::size_t>(m.nb) * H));
            std::vector<double> tsig(nsig * N);
            for (std::size_t i = 0; i < nsig; i += 2) {
                const bool two = i + 1 < nsig;
                fft.inverse_pair(&sig[i * H], two ? &sig[(i + 1) * H] : nullptr, &tsig[i * N], two ? &tsig[(i + 1) * N] : nullptr);
            }
            const double* th = child ? &tsig[static_cast<std::size_t>(m.nb) * N] : nullptr;
            std::vector<double> tip(N, 0.0);  // v(L, t) = sum_j dv_j(t), v(0) = 0 at the clamp
            for (int j = 0; j < m.nb; ++j) {
                double* out = &spectral_angles[static_cast<std::size_t>(br.bones[j]) * N];
                const double* dv = &tsig[static_cast<std::size_t>(j) * N];
                for (std::size_t t = 0; t < N; ++t) out[t] = (th ? th[t] : 0.0) + std::atan(dv[t] / m.len[j]), tip[t] += dv[t];
            }
            s.peak_sway = peak_sway(tip, m.len);
        } else {
            // (b) Superposition (eq. 5) on the fine grid, force band-limited between samples.
            const double K = kSuperpositionRefine;
            std::vector<double> ff(modes * NF);
            std::vector<cpx> spec, half(NF / 2 + 1);
            for (std::size_t r = 0; r < modes; ++r) {
                fft.forward(&f[r * N], spec);
                std::fill(half.begin(), half.end(), cpx(0));
                for (std::size_t k = 0; k < (N + 1) / 2; ++k) half[k] = K * spec[k];
                fft_fine.inverse_half(half.data(), &ff[r * NF]);
            }
            s.ax.assign(NF, 0.0);
            s.ay.assign(NF, 0.0);
            s.alpha.assign(NF, 0.0);
            if (child) {
                const BranchModel& pm = models[br.parent];
                const BranchState& ps = states[br.parent];
                for (std::size_t t = 0; t < NF; ++t) {
                    glm::dvec2 a = glm::dvec2(ps.ax[t], ps.ay[t]) + ps.alpha[t] * r90(rel);
                    double al = ps.alpha[t];
                    for (int r = 0; r < pm.modes; ++r) {
                        const double qdd = ps.qdd[r * NF + t];
                        a += qdd * pm.dn[r * pns + pi];
                        al += qdd * pm.sn[r * pns + pi];
                    }
                    s.ax[t] = a.x;
                    s.ay[t] = a.y;
                    s.alpha[t] = al;
                }
            }
            s.qdd.assign(modes * NF, 0.0);
            std::vector<double> fr(NF), q, qd;
            for (std::size_t r = 0; r < modes; ++r) {
                for (std::size_t t = 0; t < NF; ++t) {
                    fr[t] = ff[r * NF + t];
                    if (child && opt.base_inertia) fr[t] -= s.ax[t] * m.gn[r].x + s.ay[t] * m.gn[r].y + s.alpha[t] * m.gs[r];
                }
                const double w = m.beam.omega(static_cast<int>(r)), c = m.beam.damping();
                superposition_periodic(w, c, period_s, fr, q, qd);
                for (std::size_t t = 0; t < NF; ++t)
                    s.qdd[r * NF + t] = fr[t] - c * w * w * qd[t] - w * w * q[t];  // eq. (2)
                for (std::size_t t = 0; t < N; ++t) s.q[r * N + t] = q[t * kSuperpositionRefine];
            }
        }
    };

    // Top-down, one depth level at a time; branches of a level are independent.
    int max_depth = 0;
    for (const Branch& b : branches) max_depth = std::max(max_depth, b.depth);
    std::vector<std::vector<int>> levels(static_cast<std::size_t>(max_depth + 1));
    for (std::size_t i = 0; i < branches.size(); ++i) levels[branches[i].depth].push_back(static_cast<int>(i));
    for (const auto& lv : levels)
        parallel_for(static_cast<int>(lv.size()), opt.threads, [&](int i) { solve_branch(lv[i]); });

    // Length-preserving pose: bone j's world angle = base rotation + atan((v_{j+1} - v_j) / l_j).
    PlantLoop loop;
    loop.n_times = n_times;
    loop.peak_sway.assign(branches.size(), 0.0);
    if (!super) {
        for (std::size_t i = 0; i < branches.size(); ++i) loop.peak_sway[i] = states[i].peak_sway;
        loop.bone_angle = std::move(spectral_angles);
        return loop;
    }
    loop.bone_angle.assign(rig.bones.size() * N, 0.0);
    parallel_for(static_cast<int>(branches.size()), opt.threads, [&](int bi) {
        const Branch& br = branches[bi];
        const BranchModel& m = models[bi];
        const BranchState& s = states[bi];
        const auto ns = static_cast<std::size_t>(m.nb + 1);
        std::vector<double> v(ns), tip(N);
        for (std::size_t t = 0; t < N; ++t) {
            for (std::size_t i = 0; i < ns; ++i) {
                double sum = 0;
                for (int r = 0; r < m.modes; ++r) sum += m.vn[r * ns + i] * s.q[r * N + t];
                v[i] = sum;
            }
            for (int j = 0; j < m.nb; ++j)
                loop.bone_angle[static_cast<std::size_t>(br.bones[j]) * N + t] =
                    s.theta_base[t] + std::atan((v[j + 1] - v[j]) / m.len[j]);
            tip[t] = v[ns - 1];
        }
        loop.peak_sway[static_cast<std::size_t>(bi)] = peak_sway(tip, m.len);
    });
    return loop;
}

Motion compress_plant_loop(const RigData& rig_in, const PlantLoop& loop, double period_s, double fps,
                           const PlantOptions& opt, PlantReport* report) {
    Result<RigData> rr = with_topology(rig_in);
    Motion motion;
    motion.source = "plant";
    motion.period = period_s;
    motion.fps = fps;
    motion.periodic = true;
    if (!rr || rig_in.bones.empty() || loop.n_times < 2) return motion;
    const RigData& rig = rr.value();
    const auto N = static_cast<std::size_t>(loop.n_times);
    const std::size_t nb = rig.bones.size();
    const std::size_t kmax = (N - 1) / 2;  // harmonics below Nyquist
    const Fft fft(N);

    // World-angle spectra W_b: mean and c_k = 2 X_k / N of each bone's loop.
    std::vector<double> wmean(nb);
    std::vector<cpx> wc(nb * kmax);
    const std::size_t H = N / 2 + 1;
    parallel_for(static_cast<int>((nb + 1) / 2), opt.threads, [&](int pair) {
        std::vector<cpx> spec(2 * H);
        const std::size_t b0 = 2 * static_cast<std::size_t>(pair);
        const bool two = b0 + 1 < nb;
        fft.forward_pair(&loop.bone_angle[b0 * N], two ? &loop.bone_angle[(b0 + 1) * N] : nullptr, spec.data(),
                         two ? spec.data() + H : nullptr);
        const double n = static_cast<double>(N);
        for (std::size_t b = b0; b < b0 + (two ? 2 : 1); ++b) {
            const cpx* sp = spec.data() + (b - b0) * H;
            wmean[b] = sp[0].real() / n;
            for (std::size_t k = 1; k <= kmax; ++k) wc[b * kmax + k - 1] = 2.0 * sp[k] / n;
        }
    });
    std::vector<double> len(nb);
    for (std::size_t b = 0; b < nb; ++b)
        len[b] = glm::length(rig.nodes[rig.bones[b].to].pos - rig.nodes[rig.bones[b].from].pos);
    // Bones in each bone's subtree (itself included): the error of a bone's world angle moves its
    // end node, and every node below it sums such errors along its path.
    std::vector<double> subtree(nb, 1.0);
    {
        std::vector<std::vector<int>> starts(rig.nodes.size());
        for (std::size_t b = 0; b < nb; ++b) starts[rig.bones[b].from].push_back(static_cast<int>(b));
        for (auto it = rig.bone_order.rbegin(); it != rig.bone_order.rend(); ++it)
            for (int c : starts[rig.bones[*it].to]) subtree[*it] += subtree[c];
    }

    // Channels (Fourier compression, method.md 3.4): bone b stores x_b = theta_b - theta^_ref(b), relative to the
    // RECONSTRUCTED world angle of its reference (closed loop), so that a reference's error is
    // not inherited: the world angle evaluated is theta^_b = x^_b + theta^_ref(b), and its error
    // is bone b's own quantisation. Every coefficient is quantised on the step
    //   s_b = delta / (l_b sqrt(n_b))     (l_b px length, n_b bones in its subtree)
    // (a world-angle error e moves the bone's end by l_b e, and a node's error sums those along
    // its path, so bones many paths share get finer steps); K_b is the last non-zero harmonic,
    // which makes the truncation a result of the quantisation. delta is then shrunk until the
    // evaluated nodes are within error_px of the loop.
    const std::vector<int> ref = channel_references(rig, opt.channels);
    std::vector<cpx> qc(nb * kmax), hc(nb * kmax);  // stored local / reconstructed world coefficients
    std::vector<double> qmean(nb), hmean(nb), step(nb);
    std::vector<int> kept(nb);
    auto quantise = [&](double delta) {
        for (int b : rig.bone_order) {
            const std::size_t u = static_cast<std::size_t>(b);
            const int r = ref[u];
            const cpx* base = r >= 0 ? &hc[static_cast<std::size_t>(r) * kmax] : nullptr;
            const double bm = r >= 0 ? hmean[static_cast<std::size_t>(r)] : 0.0;
            qmean[u] = static_cast<float>(wmean[u] - bm);
            hmean[u] = bm + qmean[u];
            const double st = static_cast<float>(delta / (std::max(len[u], 1e-9) * std::sqrt(subtree[u])));
            step[u] = st;
            int last = 0;
            for (std::size_t k = 0; k < kmax; ++k) {
                const cpx x = wc[u * kmax + k] - (base ? base[k] : cpx(0));
                // (+ 0.0: a small negative rounds to -0, which the packed file reads back as +0;
                // the motion in memory, which `run` renders and exports, must equal its file)
                const cpx q = st > 0 ? cpx(st * std::nearbyint(x.real() / st) + 0.0, st * std::nearbyint(x.imag() / st) + 0.0) : x;
                qc[u * kmax + k] = q;
                if (q != cpx(0)) last = static_cast<int>(k) + 1;
            }
            kept[u] = last;
            for (std::size_t k = 0; k < kmax; ++k)
                hc[u * kmax + k] = (k < static_cast<std::size_t>(last) ? qc[u * kmax + k] : cpx(0)) + (base ? base[k] : cpx(0));
        }
    };

    // Verification by evaluation: node positions of the stored motion against the loop, both by
    // forward kinematics in one sweep per sample. The stored angles are within a small d of the
    // exact ones, so their cos/sin come from the angle-addition formulas with cos d, sin d by
    // Taylor series (|d| < 0.02: remainder < 1e-18), std::cos/sin otherwise.
    const std::size_t nn = rig.nodes.size();
    std::vector<double> approx(nb * N);
    auto measure = [&] {
        parallel_for(static_cast<int>((nb + 1) / 2), opt.threads, [&](int pair) {
            std::vector<cpx> half(2 * H, 0.0);
            const std::size_t b0 = 2 * static_cast<std::size_t>(pair);
            const bool two = b0 + 1 < nb;
            const double n = static_cast<double>(N);
            for (std::size_t b = b0; b < b0 + (two ? 2 : 1); ++b) {
                cpx* h = half.data() + (b - b0) * H;
                h[0] = hmean[b] * n;
                for (std::size_t k = 1; k <= kmax; ++k) h[k] = hc[b * kmax + k - 1] * (n / 2);
            }
            fft.inverse_pair(half.data(), two ? half.data() + H : nullptr, &approx[b0 * N], two ? &approx[(b0 + 1) * N] : nullptr);
        });
        std::vector<double> worst_t(N, 0.0);
        parallel_for(static_cast<int>(N), opt.threads, [&](int ti) {
            const auto t = static_cast<std::size_t>(ti);
            std::vector<glm::dvec2> pe(nn), pa(nn);
            for (int r : rig.roots) pe[r] = pa[r] = rig.nodes[r].pos;
            double w = 0;
            for (int b : rig.bone_order) {
                const Bone& bone = rig.bones[b];
                const auto u = static_cast<std::size_t>(b);
                const glm::dvec2 v = rig.nodes[bone.to].pos - rig.nodes[bone.from].pos;
                const double a = loop.bone_angle[u * N + t];
                const double c = std::cos(a), sn = std::sin(a);
                const double d = approx[u * N + t] - a;
                double cd, sd;
                if (std::abs(d) < 0.02) {
                    const double d2 = d * d;
                    cd = 1 - d2 / 2 * (1 - d2 / 12 * (1 - d2 / 30));
                    sd = d * (1 - d2 / 6 * (1 - d2 / 20 * (1 - d2 / 42)));
                } else {
                    cd = std::cos(d);
                    sd = std::sin(d);
                }
                const double ca = c * cd - sn * sd, sa = sn * cd + c * sd;
                pe[bone.to] = pe[bone.from] + glm::dvec2(c * v.x - sn * v.y, sn * v.x + c * v.y);
                pa[bone.to] = pa[bone.from] + glm::dvec2(ca * v.x - sa * v.y, sa * v.x + ca * v.y);
                w = std::max(w, glm::length(pa[bone.to] - pe[bone.to]));
            }
            worst_t[t] = w;
        });
        return *std::max_element(worst_t.begin(), worst_t.end());
    };
    const double eps = opt.error_px;
    double delta = kQuantumPerErrorPx * eps, accepted_err = 0;
    for (int round = 0;; ++round) {
        quantise(round < 24 ? delta : 0.0);
        accepted_err = measure();
        if (accepted_err <= eps || round >= 24) break;
        delta *= 0.7;
    }

    long numbers = 0, harmonics = 0;
    motion.channels.resize(nb);
    for (std::size_t b = 0; b < nb; ++b) {
        Channel& c = motion.channels[b];
        c.kind = ref[b] >= 0 ? ChannelKind::BoneLocalAngle : ChannelKind::BoneAngle;
        c.index = static_cast<int>(b);
        c.parent = ref[b];
        c.mean = qmean[b];
        c.step = step[b];
        c.harmonics.assign(qc.begin() + static_cast<long>(b * kmax), qc.begin() + static_cast<long>(b * kmax) + kept[b]);
        numbers += channel_numbers(c);
        harmonics += kept[b];
    }
    if (report) {
        const long frames = motion_frame_count(period_s, fps, true);
        report->bones = static_cast<int>(nb);
        report->branches = static_cast<int>(extract_branches(rig).size());
        report->max_error_px = accepted_err;
        report->harmonics_kept = static_cast<int>(harmonics);
        report->compression_ratio = static_cast<double>(frames) * static_cast<double>(rig.nodes.size()) * 2.0 /
                                    static_cast<double>(std::max(1L, numbers));
        report->time_samples = loop.n_times;
    }
    return motion;
}

std::vector<OverSway> over_sway(const RigData& rig, const std::vector<Branch>& branches,
                                const std::vector<double>& peak_sway) {
    std::vector<OverSway> out;
    for (std::size_t g = 0; g < rig.groups.size(); ++g) {
        OverSway o;
        o.group = static_cast<int>(g);
        for (std::size_t i = 0; i < branches.size() && i < peak_sway.size(); ++i) {
            if (branches[i].group != o.group) continue;
            ++o.group_branches;
            if (!(peak_sway[i] <= kLinearSwayLimit)) {  // NaN counts as over
                ++o.branches;
                if (o.first_bone < 0 || !(peak_sway[i] <= o.peak)) {
                    o.peak = peak_sway[i];
                    o.first_bone = branches[i].bones.front();
                    o.length_px = branches[i].length_px;
                }
            }
        }
        if (o.branches > 0) out.push_back(o);
    }
    return out;
}

Result<Motion> bake_plant_from_drag(const RigData& rig, const std::vector<double>& drag_per_cd, int n_times,
                                    double period_s, double fps, double pixels_per_metre, double reference_speed,
                                    double air_density, const PlantOptions& opt, PlantReport* report) {
    const auto t0 = std::chrono::steady_clock::now();
    if (!(fps > 0)) return Error{"", "loop/fps", "fps must be > 0"};
    if (!(opt.error_px > 0)) return Error{"", "solver/error_px", "error_px must be > 0"};
    Result<PlantLoop> loop =
        solve_plant_loop(rig, drag_per_cd, n_times, period_s, pixels_per_metre, reference_speed, air_density, opt);
    if (!loop) return loop.error();
    Motion m = compress_plant_loop(rig, loop.value(), period_s, fps, opt, report);
    if (report) {
        const std::vector<Branch> branches = extract_branches(rig);
        report->over_sway = over_sway(rig, branches, loop->peak_sway);
        for (std::size_t i = 0; i < branches.size() && i < loop->peak_sway.size(); ++i)
            if (loop->peak_sway[i] > report->max_tip_sway)
                report->max_tip_sway = loop->peak_sway[i], report->max_tip_sway_group = branches[i].group;
    }
    if (report) report->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return m;
}

Result<Motion> bake_plant(const RigData& rig, const WindParams& wind, double period_s, double fps,
                          double pixels_per_metre, const PlantOptions& opt, PlantReport* report) {
    const auto t0 = std::chrono::steady_clock::now();
    if (Status s = check_inputs(rig, period_s, pixels_per_metre); !s) return s.error();
    Result<RigData> rr = with_topology(rig);
    if (!rr) return rr.error();
    Result<WindField> w = WindField::make(wind, period_s, pixels_per_metre);
    if (!w) return w.error();
    const int n = opt.time_samples > 0 ? opt.time_samples : auto_time_samples(wind, period_s, fps);
    const std::vector<double> drag = bone_drag_per_cd(w.value(), rr.value(), n, wind.air_density);
    const double wind_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    Result<Motion> m = bake_plant_from_drag(rr.value(), drag, n, period_s, fps, pixels_per_metre,
                                            reference_wind_speed(wind), wind.air_density, opt, report);
    if (report) {
        report->wind_seconds = wind_s;
        report->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }
    return m;
}

}  // namespace dyntex
