// dyntex rig
#include "command.hpp"

namespace dyntex::tool {

void add_rig_command(CLI::App& app, GlobalOptions& g) {
    auto* cmd = app.add_subcommand("rig", "(not built yet)");
    cmd->callback([&g] {
        (void)g;
        exit_status() = report(Error{"", "", "dyntex rig is not built yet", 1});
    });
}

}  // namespace dyntex::tool
