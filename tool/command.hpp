#pragma once
#include <algorithm>
#include <chrono>
#include <cmath>
// What every dyntex subcommand shares: global options, progress, error reporting.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <string>
#include <vector>

#include "dyntex/core/shot.hpp"
#include "dyntex/core/status.hpp"
#include "dyntex/rig/regions.hpp"

namespace dyntex::tool {

struct GlobalOptions {
    bool quiet = false;
    int threads = 0;  ///< 0 = all cores
    bool stats = false;
    /// --set POINTER=VALUE: changes to the shot file, in the order given (ShotOverride).
    std::vector<std::string> set;
};

/// Set by a subcommand's callback: the process exit status.
int& exit_status();

/// Prints "dyntex: <file>: <where>: <message>" to stderr and returns the error's exit code.
int report(const Error& e);

/// Progress on long work: a bar on a terminal, plain lines otherwise, nothing with --quiet.
class Progress {
public:
    Progress(const GlobalOptions& g, std::string label, long total);
    void step(long done);
    void finish();
    ~Progress();

private:
    bool quiet_, tty_;
    std::string label_;
    long total_, last_printed_ = -1;
    bool finished_ = false;
    std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
    /// ", 1 min 20 s left" from the pace so far; empty when done, and before a twentieth of the
    /// work (at least 3 steps) is: the first steps carry the start-up and, with frames rendered
    /// side by side, finish together, so a pace from them said 6 min 38 s for a 2 min 17 s render.
    [[nodiscard]] std::string time_left(long done) const;
};

/// The non-blank items of `s` between `sep`s.
std::vector<std::string> split(const std::string& s, char sep);
/// Whether a non-blank `s` has a blank item between `sep`s ("1,,2", "1,", ",1"): the lists
/// refuse one as a typo (an item left out) rather than skip it.
bool has_blank_item(const std::string& s, char sep);

/// The whole string as a number, no trailing junk; a double must be finite ("nan" and "inf"
/// are refused: they give null positions and winds).
bool parse_number(const std::string& s, double& v);
bool parse_number(const std::string& s, long& v);
/// A command-line number check: finite (CLI11's ranges let "nan" through) and in [lo, hi], or
/// (lo, hi] with `above_lo`; the message says so in figures ("above 0 and at most 3600").
CLI::Validator number_in(double lo, double hi, bool above_lo = false);
/// --drop-frame at a loop of `fps`: a usage error unless it is 29.97 or 59.94 (drop_frame_refusal).
Status drop_frame_usable(double fps);
/// "t1,t2,..." in seconds, or a usage error (exit 2) at `option`.
Result<std::vector<double>> parse_times(const std::string& text, const std::string& option);
/// Frame numbers "1001-1240", "1001-1240x2" (every second), "1001,1005,1010-1020" (ranges
/// inclusive; a leading '-' is a sign: "-10--1"), in the order given, each once (a frame named
/// twice is rendered once); at most `max_frames` of them, each an int. A usage error (exit 2) at
/// `option` otherwise.
Result<std::vector<long>> parse_frame_list(const std::string& text, const std::string& option, long max_frames);
/// Frames as parse_frame_list reads them back, in their order: runs of one step as "a-b" (step 1)
/// or "a-bxN", others one by one ("1001-1010,1020,1030-1050x2"; "" for none).
std::string frame_list_text(const std::vector<int>& frames);

/// Adds `--set POINTER=VALUE` (repeatable) to a subcommand that reads a shot, into g.set.
void add_set_option(CLI::App* cmd, GlobalOptions& g);
/// The shot at `path` with the command line's --set changes (load_shot with g.set).
Result<ShotData> load_shot_with_set(const GlobalOptions& g, const std::string& path);

/// Info line to stderr unless --quiet.
void info(const GlobalOptions& g, const std::string& line);
/// What the layer reader skipped or approximated in `file` (LayerStack::notes), one info line
/// each: "note: FILE: ...".
void layer_notes(const GlobalOptions& g, const std::string& file, const std::vector<std::string>& notes);
/// A note for each rigged layer where parts cross in the one layer (LayerRegionReport::
/// crossing_pixels over 0.5 % of its opaque pixels): they tear apart when they move.
void crossing_notes(const GlobalOptions& g, const std::vector<LayerRegionReport>& layers);

// One function per subcommand file (tool/cmd_<name>.cpp).
void add_run_command(CLI::App& app, GlobalOptions& g);
void add_inspect_command(CLI::App& app, GlobalOptions& g);
void add_check_command(CLI::App& app, GlobalOptions& g);
void add_rig_command(CLI::App& app, GlobalOptions& g);
void add_init_command(CLI::App& app, GlobalOptions& g);
void add_bake_command(CLI::App& app, GlobalOptions& g);
void add_pose_command(CLI::App& app, GlobalOptions& g);
void add_wind_command(CLI::App& app, GlobalOptions& g);
void add_render_command(CLI::App& app, GlobalOptions& g);
void add_export_command(CLI::App& app, GlobalOptions& g);

}  // namespace dyntex::tool
