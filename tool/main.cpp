// dyntex: a layered still and a skeleton in, a physically simulated seamless loop out.
#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>
#include <iostream>
#include <limits>
#include <new>
#include <string>
#include <thread>
#include <unordered_set>
#include <vector>

#include "command.hpp"
#include "dyntex/core/shot.hpp"
#include "dyntex/formats/atomic_file.hpp"
#include "dyntex/formats/shot_json.hpp"

namespace dyntex::tool {

int& exit_status() {
    static int status = 0;
    return status;
}

int report(const Error& e) {
    std::cerr << "dyntex: " << e.to_string() << "\n";
    return e.exit_code;
}

namespace {

bool blank(const std::string& t) { return t.find_first_not_of(" \t") == std::string::npos; }

// Every item of `s` between `sep`s, blank ones included, and the empty one after a trailing `sep`.
std::vector<std::string> all_items(const std::string& s, char sep) {
    std::vector<std::string> out;
    std::size_t from = 0;
    for (std::size_t to; (to = s.find(sep, from)) != std::string::npos; from = to + 1) out.push_back(s.substr(from, to - from));
    out.push_back(s.substr(from));
    return out;
}

}  // namespace

std::vector<std::string> split(const std::string& s, char sep) {
    std::vector<std::string> out;
    for (std::string& item : all_items(s, sep))
        if (!blank(item)) out.push_back(std::move(item));
    return out;
}

bool has_blank_item(const std::string& s, char sep) {
    if (blank(s)) return false;  // blank as a whole: no items
    const std::vector<std::string> items = all_items(s, sep);
    return std::any_of(items.begin(), items.end(), blank);
}

bool parse_number(const std::string& s, double& v) {
    try {
        std::size_t used = 0;
        v = std::stod(s, &used);
        return std::isfinite(v) && s.find_first_not_of(" \t", used) == std::string::npos;
    } catch (const std::exception&) {
        return false;
    }
}

bool parse_number(const std::string& s, long& v) {
    try {
        std::size_t used = 0;
        v = std::stol(s, &used);
        return s.find_first_not_of(" \t", used) == std::string::npos;
    } catch (const std::exception&) {
        return false;
    }
}

CLI::Validator number_in(double lo, double hi, bool above_lo) {
    const std::string range =
        (above_lo ? "above " : "from ") + figure(lo, 10) + (above_lo ? " and at most " : " to ") + figure(hi, 10);
    return CLI::Validator(
        [=](std::string& text) -> std::string {
            double v = 0;
            if (!parse_number(text, v) || (above_lo ? !(v > lo) : !(v >= lo)) || !(v <= hi))
                return "'" + text + "' is not a number " + range;
            return {};
        },
        "NUMBER " + range);
}

Result<std::vector<double>> parse_times(const std::string& text, const std::string& option) {
    std::vector<double> ts;
    if (has_blank_item(text, ','))
        return Error{"", option, "'" + text + "' has an empty item (two commas in a row, or one at an end)", 2};
    for (const auto& item : split(text, ',')) {
        double t;
        if (!parse_number(item, t)) return Error{"", option, "'" + item + "' is not a time in seconds", 2};
        ts.push_back(t);
    }
    if (ts.empty()) return Error{"", option, "give at least one time", 2};
    return ts;
}

Status drop_frame_usable(double fps) {
    if (const std::string why = drop_frame_refusal(fps); !why.empty()) return Error{"", "--drop-frame", why, 2};
    return {};
}

Result<std::vector<long>> parse_frame_list(const std::string& text, const std::string& option, long max_frames) {
    auto bad = [&](const std::string& why) { return Error{"", option + " " + text, why, 2}; };
    const std::string forms = " (use 1001-1240, 1001-1240x2 or 1001,1005)";
    auto frame = [](const std::string& s, long& f) {
        return parse_number(s, f) && f >= std::numeric_limits<int>::min() && f <= std::numeric_limits<int>::max();
    };
    std::vector<long> out;
    std::unordered_set<long> seen;
    // "1001,,1005" is a frame left out, not a list of two.
    if (has_blank_item(text, ',')) return bad("an item is empty (two commas in a row, or one at an end)" + forms);
    for (const std::string& item : split(text, ',')) {
        const std::size_t dash = item.find('-', 1);
        long a = 0, b = 0, step = 1;
        if (dash == std::string::npos) {
            if (!frame(item, a)) return bad("'" + item + "' is not a frame number" + forms);
            b = a;
        } else {
            const std::string last = item.substr(dash + 1);
            const std::size_t x = last.find('x');
            if (!frame(item.substr(0, dash), a) || !frame(last.substr(0, x), b) ||
                (x != std::string::npos && !parse_number(last.substr(x + 1), step)))
                return bad("cannot read '" + item + "'" + forms);
            if (step <= 0) return bad("'" + item + "' steps by " + std::to_string(step) + ": a step is at least 1");
            if (b < a) return bad("'" + item + "' is an empty range");
        }
        // (A range up to INT_MAX must not overflow; over max_frames is a typo, not a shot.)
        if ((b - a) / step + 1 > max_frames - static_cast<long>(out.size()))
            return bad("more than " + std::to_string(max_frames) + " frames");
        for (long f = a; f <= b; f += step)
            if (seen.insert(f).second) out.push_back(f);
    }
    if (out.empty()) return bad("give at least one frame");
    return out;
}

std::string frame_list_text(const std::vector<int>& f) {
    std::string out;
    for (std::size_t i = 0; i < f.size();) {
        // The longest run from i with one positive step; two frames a step apart only for step 1.
        // A run of a larger step stops before a frame that begins a run of consecutive ones
        // ("1003,1006,1009-1010", not "1003-1009x3,1010").
        auto diff = [&](std::size_t k) { return static_cast<long>(f[k + 1]) - f[k]; };
        std::size_t j = i;
        const long step = i + 1 < f.size() ? diff(i) : 0;
        if (step > 0)
            while (j + 1 < f.size() && diff(j) == step && !(step > 1 && j + 2 < f.size() && diff(j + 1) == 1)) ++j;
        const std::size_t n = j - i + 1;
        if (!out.empty()) out += ',';
        if (step > 0 && (n >= 3 || (n == 2 && step == 1))) {
            out += std::to_string(f[i]) + "-" + std::to_string(f[j]) + (step > 1 ? "x" + std::to_string(step) : "");
            i = j + 1;
        } else {
            out += std::to_string(f[i]);
            ++i;
        }
    }
    return out;
}

void info(const GlobalOptions& g, const std::string& line) {
    if (!g.quiet) std::cerr << line << "\n";
}

void layer_notes(const GlobalOptions& g, const std::string& file, const std::vector<std::string>& notes) {
    for (const std::string& n : notes) info(g, "note: " + file + ": " + n);
}

void crossing_notes(const GlobalOptions& g, const std::vector<LayerRegionReport>& layers) {
    for (const LayerRegionReport& r : layers) {
        if (r.bones == 0 || r.crossing_share() <= 0.005) continue;
        char share[32];
        std::snprintf(share, sizeof share, "%.1f %%", 100.0 * r.crossing_share());
        info(g, "note: layer '" + r.layer + "': parts that share no joint cross over " + share +
                    " of its paint; each crossing goes to one of them and the other has no paint there, so they "
                    "tear apart when they move: put overlapping parts on separate layers");
    }
}

void add_set_option(CLI::App* cmd, GlobalOptions& g) {
    cmd->add_option("--set", g.set,
                    "POINTER=VALUE: a value of the shot file (under /rig, of the rig file it names) changed for this "
                    "command only (repeatable, in order), e.g. --set /wind/seed=2 --set /rig/groups/leaf/A0=0.05; "
                    "VALUE is JSON, or else text")
        ->allow_extra_args(false)  // one POINTER=VALUE an occurrence, never the shot after it
        ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll)
        ->check(CLI::Validator(
            [](std::string& text) -> std::string {
                Result<ShotOverride> o = parse_shot_override(text);
                return o ? std::string() : o.error().message;
            },
            "POINTER=VALUE"));
}

Result<ShotData> load_shot_with_set(const GlobalOptions& g, const std::string& path) {
    std::vector<ShotOverride> set;
    for (const std::string& text : g.set) {
        Result<ShotOverride> o = parse_shot_override(text);
        if (!o) return o.error();
        set.push_back(std::move(o.value()));
    }
    return load_shot(path, set);
}

Progress::Progress(const GlobalOptions& g, std::string label, long total)
    : quiet_(g.quiet), tty_(isatty(2) != 0), label_(std::move(label)), total_(total) {}

std::string Progress::time_left(long done) const {
    if (done < std::max(3L, total_ / 20) || done >= total_) return {};
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    const long left = std::lround(elapsed / static_cast<double>(done) * static_cast<double>(total_ - done));
    char b[48];
    if (left < 1) return ", under 1 s left";
    if (left >= 60) std::snprintf(b, sizeof b, ", %ld min %02ld s left", left / 60, left % 60);
    else std::snprintf(b, sizeof b, ", %ld s left", left);
    return b;
}

void Progress::step(long done) {
    if (quiet_ || total_ <= 0) return;
    if (tty_) {
        const int width = 30;
        const long filled = done * width / total_;
        // (padded: a shorter "left" must cover the longer one before it)
        std::fprintf(stderr, "\r%s [%s%s] %ld/%ld%-22s", label_.c_str(), std::string(static_cast<std::size_t>(filled), '#').c_str(),
                     std::string(static_cast<std::size_t>(width - filled), '.').c_str(), done, total_, time_left(done).c_str());
        std::fflush(stderr);
    } else {
        // Plain lines, at most about ten per task, for logs.
        const long bucket = done * 10 / total_;
        if (bucket != last_printed_) {
            std::fprintf(stderr, "%s %ld/%ld%s\n", label_.c_str(), done, total_, time_left(done).c_str());
            last_printed_ = bucket;
        }
    }
}

void Progress::finish() {
    if (finished_) return;
    finished_ = true;
    if (!quiet_ && tty_ && total_ > 0) std::fprintf(stderr, "\n");
}

Progress::~Progress() { finish(); }

}  // namespace dyntex::tool

namespace {

// Ctrl-C, a closed terminal or a farm's SIGTERM: the command's unfinished outputs (the hidden
// temporaries it is writing) are removed, and it exits with 128 + the signal, as a shell reports
// a process the signal stopped. The signals are blocked here, before any thread starts (threads
// inherit the mask), and taken by one thread with sigwait(), where ordinary code may run, as it
// may not in a signal handler. A render's finished plates stay; `--skip-existing` resumes.
void remove_unfinished_outputs_on_interrupt() {
    sigset_t set;
    sigemptyset(&set);
    for (int sig : {SIGINT, SIGTERM, SIGHUP}) sigaddset(&set, sig);
    if (pthread_sigmask(SIG_BLOCK, &set, nullptr) != 0) return;
    try {
        std::thread([set] {
            int sig = 0;
            if (sigwait(&set, &sig) != 0) sig = SIGTERM;
            const int n = dyntex::remove_live_temporaries();
            const char* name = sig == SIGINT ? "SIGINT" : sig == SIGHUP ? "SIGHUP" : "SIGTERM";
            const std::string msg = std::string("\ndyntex: stopped by ") + name + "; removed " +
                                    dyntex::count(n, "unfinished output", "unfinished outputs") + "\n";
            [[maybe_unused]] const ssize_t w = ::write(STDERR_FILENO, msg.data(), msg.size());
            std::_Exit(128 + sig);
        }).detach();
    } catch (const std::exception&) {
        pthread_sigmask(SIG_UNBLOCK, &set, nullptr);  // no thread: the signals' default action
    }
}

// A misspelt subcommand or option, after CLI11 refused the command line: says which was meant
// ("'rendr' is not a subcommand; did you mean 'render'?", "'--framse' is not an option; did you
// mean '--frames'?"), where CLI11 says only that a subcommand is required, that an argument was
// not expected, or that an option it hid is missing. False when nothing is near one.
bool explain_misspelling(const CLI::App& app) {
    if (app.get_subcommands().empty()) {
        std::vector<std::string> names;
        for (const CLI::App* sub : app.get_subcommands({})) names.push_back(sub->get_name());
        for (const std::string& word : app.remaining()) {
            if (word.empty() || word[0] == '-') continue;
            const std::string near = dyntex::closest_match(word, names);
            std::string all;
            for (const std::string& n : names) all += (all.empty() ? "" : ", ") + n;
            std::cerr << "dyntex: '" << word << "' is not a subcommand" << (near.empty() ? "" : "; did you mean '" + near + "'?")
                      << " (the subcommands: " << all << "; dyntex --help tells what each does)\n";
            return true;
        }
        return false;
    }
    // The subcommand's own options and the global ones (which may follow it).
    const CLI::App* sub = app.get_subcommands().back();
    std::vector<std::string> names;
    for (const CLI::App* a : {sub, &app})
        for (const CLI::Option* o : a->get_options())
            for (const std::string& n : o->get_lnames()) names.push_back("--" + n);
    for (const std::string& word : app.remaining(true)) {
        if (word.size() < 3 || word.compare(0, 2, "--") != 0) continue;
        const std::string name = word.substr(0, word.find('='));
        const std::string near = dyntex::closest_match(name, names);
        if (near.empty()) continue;
        if (near == name)  // the subcommand's own option, given before the subcommand
            std::cerr << "dyntex: '" << name << "' is an option of dyntex " << sub->get_name() << ": give it after '"
                      << sub->get_name() << "' (dyntex " << sub->get_name() << " ... " << name << " ...)\n";
        else
            std::cerr << "dyntex " << sub->get_name() << ": '" << word << "' is not an option; did you mean '" << near
                      << "'? (dyntex " << sub->get_name() << " --help lists them)\n";
        return true;
    }
    return false;
}

}  // namespace

int main(int argc, char** argv) {
    using namespace dyntex::tool;
    remove_unfinished_outputs_on_interrupt();
    CLI::App app{"dyntex: turns a layered still and a skeleton into a physically simulated, seamlessly looping animation"};
    app.set_version_flag("--version", std::string("dyntex ") + DYNTEX_VERSION);
    app.require_subcommand(1);
    GlobalOptions g;
    app.add_flag("-q,--quiet", g.quiet, "no progress or information lines");
    app.add_option("-j,--threads", g.threads, "worker threads (0 = all cores); results do not depend on it")
        ->check(CLI::Range(0, 4096));
    app.add_flag("--stats", g.stats, "print the time of each stage");
    // The global options may also follow the subcommand (dyntex render SHOT ... -j 2): a
    // subcommand passes what it does not know up to dyntex (CLI11's fallthrough, which the
    // subcommands added below take from here).
    app.fallthrough();
    add_run_command(app, g);
    add_inspect_command(app, g);
    add_check_command(app, g);
    add_init_command(app, g);
    add_rig_command(app, g);
    add_bake_command(app, g);
    add_pose_command(app, g);
    add_wind_command(app, g);
    add_render_command(app, g);
    add_export_command(app, g);
    try {
        app.parse(argc, argv);
    } catch (const CLI::CallForHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForAllHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForVersion& e) {
        return app.exit(e);
    } catch (const CLI::ParseError& e) {
        if (explain_misspelling(app)) return 2;
        app.exit(e);
        return 2;  // bad command-line usage
    } catch (const std::bad_alloc&) {
        // The inputs ask for more than this machine has (outputs are only ever renamed into
        // place when complete, so nothing half-written is left).
        std::cerr << "dyntex: out of memory: the inputs ask for more than this machine has\n";
        return 1;
    } catch (const std::exception& e) {
        std::cerr << "dyntex: internal error: " << e.what() << "\n";
        return 1;
    }
    return exit_status();
}
