// dyntex pose
#include "command.hpp"

namespace dyntex::tool {

void add_pose_command(CLI::App& app, GlobalOptions& g) {
    auto* cmd = app.add_subcommand("pose", "(not built yet)");
    cmd->callback([&g] {
        (void)g;
        exit_status() = report(Error{"", "", "dyntex pose is not built yet", 1});
    });
}

}  // namespace dyntex::tool
